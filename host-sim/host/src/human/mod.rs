//! A seated person's trunk and one arm as a model directory (URDF + model.toml): the
//! generator behind `dynamocap model human-arm`.
//!
//! The pelvis sits on the chair and is the fixed root. Ten revolute joints, depth first:
//! the trunk at the omphalion (flexion, lateral bending, axial rotation), the shoulder
//! (flexion, abduction, internal rotation), elbow flexion, forearm pronation, wrist flexion
//! and deviation. Consecutive rotations of one anatomical joint share their origin and are
//! joined by massless links: the loader accepts a moving body without mass as long as the
//! mass matrix stays positive definite, which the distal segments' mass and inertia ensure
//! away from gimbal lock (`codegen`'s `degenerate` check at q = 0 and two more poses).
//!
//! **The shoulder's rotation sequence** is Z-X-Y in the axes of the ISB (Wu et al. 2005,
//! "ISB recommendation on definitions of joint coordinate systems ... Part II: shoulder,
//! elbow, wrist and hand", J Biomech 38:981-992: Z lateral, X anterior, Y along the humerus):
//! flexion-extension about the thorax's lateral axis, then abduction-adduction about the
//! floating anterior axis, then internal-external rotation about the humerus. Šenk & Chèze
//! (2006, "Rotation sequence as an important factor in shoulder kinematics", Clin Biomech
//! 21 Suppl 1:S3-S8) show that the sequence decides both what the angles mean and where
//! gimbal lock falls. A three-angle sequence is singular when its middle angle is +-90 deg,
//! the third (humeral) axis then lying along the first (thoracic) one. The ISB's own Y-X-Y
//! is singular with the arm hanging at the side (elevation 0), where every task starts;
//! X-Z-Y is singular with the arm horizontal straight forward (flexion 90), where reaching
//! goes. Z-X-Y is singular only with the humerus along the lateral axis: abduction +-90 deg,
//! the arm straight out sideways in the frontal plane (or straight across the chest, which
//! the trunk prevents). Reaching forward, drinking from a cup and combing the hair with the
//! elbow forward of the frontal plane stay well away from it; a range-of-motion test of
//! abduction passes through it. Near it the mass matrix is close to singular.
//!
//! **Segments**: de Leva 1996 ([`deleva`], Table 4, male or female), lengths scaled by
//! height/stature, masses by body mass, principal inertia m (r L)^2 from the radii of
//! gyration. The moving trunk is de Leva's upper and middle trunk with the head and neck
//! rigidly merged (head posture is not modelled); the lower trunk is the fixed pelvis. The
//! other arm is not modelled (it rests in the lap). Joint limits: AAOS normal range of
//! motion (Greene & Heckman 1994).
//!
//! **Signs** (the same anatomical motion on both sides): positive trunk flexion bends the
//! chest forward, positive lateral bending toward the modelled arm, positive trunk rotation
//! turns the chest toward the other side; positive shoulder flexion raises the arm forward,
//! abduction sideways, rotation is internal; elbow flexion, pronation, wrist flexion (toward
//! the palm) and ulnar deviation are positive. The left model is the right one mirrored
//! through the sagittal plane (see `body::mirrored`).

pub mod deleva;

mod body;
mod text;

use crate::error::{Error, Result};

/// The model's joints, tool order (depth first from the pelvis).
pub const JOINTS: [&str; 10] = [
    "trunk_flexion",
    "trunk_lateral_bending",
    "trunk_rotation",
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_flexion",
    "forearm_pronation",
    "wrist_flexion",
    "wrist_deviation",
];

/// The model's IMUs, model.toml order: sternum, upper arm (lateral, mid-segment), forearm
/// (dorsal, near the wrist), hand (dorsum).
pub const IMUS: [&str; 4] = ["imu_sternum", "imu_upper_arm", "imu_forearm", "imu_hand"];

/// The shoulder's singular configuration: `shoulder_abduction` at +-90 deg (rad).
pub const SHOULDER_SINGULAR_ABDUCTION: f64 = std::f64::consts::FRAC_PI_2;

/// Heights accepted, m (adults).
pub const HEIGHT_RANGE: (f64, f64) = (1.40, 2.10);
/// Body masses accepted, kg.
pub const MASS_RANGE: (f64, f64) = (35.0, 150.0);
/// Body mass indices accepted, kg/m^2: beyond them de Leva's proportions (from young
/// athletic adults) misrepresent the person badly.
pub const BMI_RANGE: (f64, f64) = (15.0, 50.0);

/// Which de Leva table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sex {
    /// de Leva's male table.
    Male,
    /// de Leva's female table.
    Female,
}

/// Which arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The right arm.
    Right,
    /// The left arm (the right model mirrored).
    Left,
}

impl Sex {
    /// `male` or `female`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "male" => Ok(Sex::Male),
            "female" => Ok(Sex::Female),
            _ => Err(Error::bad(format!("--sex {s}: expected male or female"))),
        }
    }
    /// Its de Leva table.
    pub fn table(self) -> &'static deleva::Table {
        match self {
            Sex::Male => &deleva::MALE,
            Sex::Female => &deleva::FEMALE,
        }
    }
}

impl Side {
    /// `right` or `left`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "right" => Ok(Side::Right),
            "left" => Ok(Side::Left),
            _ => Err(Error::bad(format!("--side {s}: expected right or left"))),
        }
    }
    /// `right` or `left`.
    pub fn name(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }
}

/// The person the model is of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Person {
    /// Standing height, m.
    pub height: f64,
    /// Body mass, kg.
    pub mass: f64,
    /// Which de Leva table.
    pub sex: Sex,
    /// Which arm.
    pub side: Side,
}

impl Person {
    /// Refuses a height, mass or body mass index outside the adult ranges ([`HEIGHT_RANGE`],
    /// [`MASS_RANGE`], [`BMI_RANGE`]) as bad input.
    pub fn check(&self) -> Result {
        let within = |v: f64, (lo, hi): (f64, f64)| v.is_finite() && v >= lo && v <= hi;
        if !within(self.height, HEIGHT_RANGE) {
            return Err(Error::bad(format!(
                "--height {} m is outside the adult range {:.2}-{:.2} m the anthropometric tables \
                 (de Leva 1996) scale to (height in metres, e.g. 1.75)",
                self.height, HEIGHT_RANGE.0, HEIGHT_RANGE.1
            )));
        }
        if !within(self.mass, MASS_RANGE) {
            return Err(Error::bad(format!(
                "--mass {} kg is outside the adult range {}-{} kg",
                self.mass, MASS_RANGE.0, MASS_RANGE.1
            )));
        }
        let bmi = self.mass / (self.height * self.height);
        if !within(bmi, BMI_RANGE) {
            return Err(Error::bad(format!(
                "--height {} m with --mass {} kg is a body mass index of {bmi:.1} kg/m^2, \
                 outside {}-{}: de Leva's segment proportions do not describe such a body",
                self.height, self.mass, BMI_RANGE.0, BMI_RANGE.1
            )));
        }
        Ok(())
    }
}

/// The text of a generated model directory.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelFiles {
    /// `model.urdf`.
    pub urdf: String,
    /// `model.toml` (naming `model.urdf`).
    pub model_toml: String,
    /// The sum of the URDF's link masses (the fixed pelvis included), kg.
    pub link_mass: f64,
}

/// The model of `person` (checked first, see [`Person::check`]).
pub fn human_arm_files(person: &Person) -> Result<ModelFiles> {
    person.check()?;
    let b = body::build(person.sex.table(), person.height, person.mass, person.side);
    Ok(ModelFiles {
        urdf: text::urdf(&b, person),
        model_toml: text::model_toml(&b, person),
        link_mass: b.links.iter().map(|l| l.mass).sum(),
    })
}
