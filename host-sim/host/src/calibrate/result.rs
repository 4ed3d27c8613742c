//! What calibration found: per IMU the registration correction, its uncertainty and the
//! directions that were not taken from the data, and the estimated gravity.

use super::gravity::GravityCalibration;
use dynamocap_codegen::LoadedModel;
use dynamocap_estimator::Mat3;

/// Why a direction was not taken from the data.
#[derive(Clone, Debug, PartialEq)]
pub enum Undetermined {
    /// Rotation about the IMU's own joint axis trades one-for-one with that joint's angle
    /// offset (no sensor further out observes the joint). Taken from the start pose when
    /// known, else kept from model.toml.
    JointAxisTwist {
        /// The joint.
        joint: String,
        /// Whether the start pose fixed it.
        from_start_pose: bool,
    },
    /// Rotation about a vertical first joint at a fixed base (its absolute angle is not
    /// observed by gravity). Kept from model.toml.
    VerticalAxisTwist {
        /// The joint.
        joint: String,
    },
    /// The posterior uncertainty stayed close to the prior in this direction (sensor frame).
    Unobserved {
        /// Unit direction in the sensor frame.
        axis: [f64; 3],
    },
}

impl std::fmt::Display for Undetermined {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Undetermined::JointAxisTwist { joint, from_start_pose: true } => {
                write!(f, "rotation about the axis of {joint}: trades with {joint}'s angle offset; taken from the start pose")
            }
            Undetermined::JointAxisTwist { joint, from_start_pose: false } => write!(
                f,
                "rotation about the axis of {joint}: trades with {joint}'s angle offset; kept from model.toml (a start pose known to 0.3 deg, --q0 with initial.known_pose_std <= 0.005, would determine it)"
            ),
            Undetermined::VerticalAxisTwist { joint } => {
                write!(f, "rotation about the vertical axis of {joint}: not observed by gravity; kept from model.toml")
            }
            Undetermined::Unobserved { axis } => write!(
                f,
                "rotation about sensor axis [{:.3}, {:.3}, {:.3}]: not observed in this trial; kept from model.toml",
                axis[0], axis[1], axis[2]
            ),
        }
    }
}

/// The result for one IMU.
#[derive(Clone, Debug)]
pub struct ImuCalibration {
    /// IMU name.
    pub name: String,
    /// The correction `C` (sensor frame): the new `R_link_sensor = R_link_sensor(model.toml) * C`.
    pub correction: Mat3<f64>,
    /// Correction angle, degrees.
    pub correction_deg: f64,
    /// Posterior standard deviation (largest over the determined directions), degrees.
    pub std_deg: f64,
    /// Directions not taken from the data.
    pub undetermined: Vec<Undetermined>,
}

/// The result of [`calibrate`](crate::calibrate::calibrate).
#[derive(Clone, Debug)]
pub struct Calibration {
    /// Per IMU, model.toml order.
    pub imus: Vec<ImuCalibration>,
    /// The start pose used, rad.
    pub q0: Vec<f64>,
    /// The estimated gravity direction (`estimate.gravity_tilt`), else `None`.
    pub gravity: Option<GravityCalibration>,
}

impl Calibration {
    /// The registration uncertainty of IMU `k` (rad): the posterior std of its determined
    /// directions; `None` when no direction was determined (the registration is then the
    /// original one).
    pub fn rotation_std(&self, k: usize) -> Option<f64> {
        self.imus
            .get(k)
            .map(|c| c.std_deg)
            .filter(|s| *s > 0.0)
            .map(f64::to_radians)
    }

    /// The estimated gravity when it was accepted (`estimate.gravity_tilt` on and the
    /// estimate not rejected): what `apply` and the written model.toml use.
    pub fn accepted_gravity(&self) -> Option<&GravityCalibration> {
        self.gravity.as_ref().filter(|g| g.rejected.is_none())
    }

    /// `model` with the calibrated registration (what `write_calibrated_model` writes and
    /// loading it gives): each IMU's rotation corrected and its uncertainty set.
    pub fn apply(&self, model: &LoadedModel) -> LoadedModel {
        let mut m = model.clone();
        if let Some(g) = self.accepted_gravity() {
            m.gravity = g.gravity;
        }
        for (k, c) in self.imus.iter().enumerate() {
            if let (Some(mount), Some(info)) = (m.imus.get_mut(k), m.imu_info.get_mut(k)) {
                mount.rot_link_sensor = mount.rot_link_sensor.mul_mat(&c.correction);
                info.rotation_std = self.rotation_std(k);
            }
        }
        m
    }
}
