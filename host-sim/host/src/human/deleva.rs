//! Segment inertia parameters of de Leva (1996), "Adjustments to Zatsiorsky-Seluyanov's
//! segment inertia parameters", J Biomech 29(9):1223-1230, Table 4: per segment and sex the
//! reference length (between the endpoints named), the mass as a fraction of body mass, the
//! centre of mass as a fraction of the length from the first endpoint, and the radii of
//! gyration about the sagittal (anterior-posterior), transverse (medio-lateral) and
//! longitudinal axes as fractions of the length, all in the anatomical position (palms
//! forward). Lengths belong to the sample's mean stature ([`Table::stature`]); this module
//! scales them by the person's height.

/// One segment's row of de Leva's Table 4.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Length between the two endpoints for the reference stature, m.
    pub length: f64,
    /// Mass, fraction of body mass.
    pub mass: f64,
    /// Centre of mass, fraction of the length from the first endpoint.
    pub com: f64,
    /// Radius of gyration about the sagittal (anterior-posterior) axis, fraction of length.
    pub r_sagittal: f64,
    /// Radius of gyration about the transverse (medio-lateral) axis, fraction of length.
    pub r_transverse: f64,
    /// Radius of gyration about the longitudinal axis, fraction of length.
    pub r_longitudinal: f64,
}

/// The rows of one sex's table that the upper-limb model uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Table {
    /// Mean stature of the sample the lengths belong to, m.
    pub stature: f64,
    /// Head and neck: vertex to mid-gonion (de Leva's "head" includes the neck).
    pub head: Segment,
    /// Upper part of the trunk: suprasternale to xiphoid.
    pub upper_trunk: Segment,
    /// Middle part of the trunk: xiphoid to omphalion.
    pub middle_trunk: Segment,
    /// Lower part of the trunk: omphalion to mid-hip (the hip joint centres' midpoint).
    pub lower_trunk: Segment,
    /// Upper arm: shoulder joint centre to elbow joint centre.
    pub upper_arm: Segment,
    /// Forearm: elbow joint centre to wrist joint centre.
    pub forearm: Segment,
    /// Hand: wrist joint centre to the third metacarpale.
    pub hand: Segment,
}

/// A row from millimetres and percentages, as the table prints them.
const fn row(
    length_mm: f64,
    mass: f64,
    com: f64,
    r_sag: f64,
    r_trans: f64,
    r_long: f64,
) -> Segment {
    Segment {
        length: length_mm / 1000.0,
        mass: mass / 100.0,
        com: com / 100.0,
        r_sagittal: r_sag / 100.0,
        r_transverse: r_trans / 100.0,
        r_longitudinal: r_long / 100.0,
    }
}

/// de Leva (1996) Table 4, males (mean stature 1741 mm).
pub const MALE: Table = Table {
    stature: 1.741,
    head: row(203.3, 6.94, 59.76, 36.2, 37.6, 31.2),
    upper_trunk: row(170.7, 15.96, 29.99, 71.6, 45.4, 65.9),
    middle_trunk: row(215.5, 16.33, 45.02, 48.2, 38.3, 46.8),
    lower_trunk: row(145.7, 11.17, 61.15, 61.5, 55.1, 58.7),
    upper_arm: row(281.7, 2.71, 57.72, 28.5, 26.9, 15.8),
    forearm: row(268.9, 1.62, 45.74, 27.6, 26.5, 12.1),
    hand: row(86.2, 0.61, 79.00, 62.8, 51.3, 40.1),
};

/// de Leva (1996) Table 4, females (mean stature 1735 mm).
pub const FEMALE: Table = Table {
    stature: 1.735,
    head: row(200.2, 6.68, 58.94, 33.0, 35.9, 31.8),
    upper_trunk: row(142.5, 15.45, 20.77, 74.6, 50.2, 71.8),
    middle_trunk: row(205.3, 14.65, 45.12, 43.3, 35.4, 41.5),
    lower_trunk: row(181.5, 12.47, 49.20, 43.3, 40.2, 44.4),
    upper_arm: row(275.1, 2.55, 57.54, 27.8, 26.0, 14.8),
    forearm: row(264.3, 1.38, 45.59, 26.1, 25.7, 9.4),
    hand: row(78.0, 0.56, 74.74, 53.1, 45.4, 33.5),
};

impl Table {
    /// The fraction of body mass the model carries: head and neck, the three trunk parts and
    /// one upper limb.
    pub fn modelled_mass_fraction(&self) -> f64 {
        self.head.mass
            + self.upper_trunk.mass
            + self.middle_trunk.mass
            + self.lower_trunk.mass
            + self.upper_arm.mass
            + self.forearm.mass
            + self.hand.mass
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The three trunk parts add up to de Leva's whole trunk (suprasternale to mid-hip) of
    /// the same table: length 531.9 / 529.3 mm, mass 43.46 / 42.57 % (male / female); a typo
    /// in a part's row breaks the sum.
    #[test]
    fn trunk_parts_add_up_to_the_whole_trunk() {
        for (t, length, mass) in [(&MALE, 0.5319, 0.4346), (&FEMALE, 0.5293, 0.4257)] {
            let parts = [t.upper_trunk, t.middle_trunk, t.lower_trunk];
            let l: f64 = parts.iter().map(|s| s.length).sum();
            let m: f64 = parts.iter().map(|s| s.mass).sum();
            assert!((l - length).abs() < 1e-9, "{l}");
            assert!((m - mass).abs() < 1e-9, "{m}");
        }
        assert!((MALE.modelled_mass_fraction() - 0.5534).abs() < 1e-9);
        assert!((FEMALE.modelled_mass_fraction() - 0.5374).abs() < 1e-9);
    }
}
