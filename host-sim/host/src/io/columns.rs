//! The names of a trial's columns (`../shared/data/README.md`): `<entity>.<field>` for the
//! blocks of an IMU, a marker or a joint's ground truth, and bare names for flags. The field
//! names are defined here once; [`crate::io::Trial`]'s typed accessors look columns up
//! through them, and writers (the simulator) name their columns with them.

use std::fmt;

/// The field names of an IMU block `<imu>.<field>`: gyroscope (rad/s) then accelerometer (m/s^2).
pub const IMU_FIELDS: [&str; 6] = ["gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z"];
/// The field names of a marker block `<marker>.<field>` (world frame, m).
pub const MARKER_FIELDS: [&str; 3] = ["x", "y", "z"];
/// The required field names of a joint ground-truth block `<joint>.<field>` (rad, rad/s, N m).
pub const JOINT_FIELDS: [&str; 3] = ["q", "qd", "tau"];
/// The optional joint ground-truth field: acceleration, rad/s^2.
pub const JOINT_ACCELERATION_FIELD: &str = "qdd";
/// The flag column of the samples where a pendulum swings freely (no actuator torque).
pub const FREE_SWING_FLAG: &str = "free_swing";
/// The column of the true sample times of a simulated trial with jittered time stamps.
pub const TRUE_TIME_COLUMN: &str = "t_true";

/// The column `<entity>.<field>`: the one place a block column's name is put together.
pub fn column_name(entity: &str, field: &str) -> String {
    format!("{entity}.{field}")
}

/// A field of an `<entity>.<field>` block ([`ImuField`], [`MarkerField`], [`JointField`]):
/// its name, and the column it names for an entity.
pub trait BlockField: Copy {
    /// The field name (`gyr_x`, `x`, `q`, ...).
    fn name(self) -> &'static str;

    /// The column of this field of `entity` (`imu_1.gyr_x`, `m1.x`, `joint_1.q`).
    fn column(self, entity: &str) -> String {
        column_name(entity, self.name())
    }
}

/// One of the six columns of an IMU block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImuField {
    /// Gyroscope x, rad/s.
    GyrX,
    /// Gyroscope y, rad/s.
    GyrY,
    /// Gyroscope z, rad/s.
    GyrZ,
    /// Accelerometer x, m/s^2.
    AccX,
    /// Accelerometer y, m/s^2.
    AccY,
    /// Accelerometer z, m/s^2.
    AccZ,
}

impl ImuField {
    /// All six, in file order ([`IMU_FIELDS`]).
    pub const ALL: [ImuField; 6] = [
        ImuField::GyrX,
        ImuField::GyrY,
        ImuField::GyrZ,
        ImuField::AccX,
        ImuField::AccY,
        ImuField::AccZ,
    ];
    /// The gyroscope's x, y, z.
    pub const GYRO: [ImuField; 3] = [ImuField::GyrX, ImuField::GyrY, ImuField::GyrZ];
    /// The accelerometer's x, y, z.
    pub const ACC: [ImuField; 3] = [ImuField::AccX, ImuField::AccY, ImuField::AccZ];
}

/// One of the three columns of a marker block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MarkerField {
    /// World x, m.
    X,
    /// World y, m.
    Y,
    /// World z, m.
    Z,
}

impl MarkerField {
    /// x, y, z, in file order ([`MARKER_FIELDS`]).
    pub const ALL: [MarkerField; 3] = [MarkerField::X, MarkerField::Y, MarkerField::Z];
}

/// [`BlockField`] for field enums whose discriminants index their names table (declared in
/// the table's order).
macro_rules! block_field_by_index {
    ($($ty:ident => $names:ident),*) => {
        $(
            impl BlockField for $ty {
                fn name(self) -> &'static str {
                    $names[self as usize]
                }
            }
        )*
    };
}

block_field_by_index!(ImuField => IMU_FIELDS, MarkerField => MARKER_FIELDS);

/// One of the ground-truth columns of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointField {
    /// Angle, rad (also a robot's encoder reading).
    Q,
    /// Velocity, rad/s.
    Qd,
    /// Generalized force, N m.
    Tau,
    /// Acceleration, rad/s^2 (optional in a trial).
    Qdd,
}

impl JointField {
    /// The required fields, in file order ([`JOINT_FIELDS`]).
    pub const REQUIRED: [JointField; 3] = [JointField::Q, JointField::Qd, JointField::Tau];
}

impl BlockField for JointField {
    fn name(self) -> &'static str {
        match self {
            JointField::Q => JOINT_FIELDS[0],
            JointField::Qd => JOINT_FIELDS[1],
            JointField::Tau => JOINT_FIELDS[2],
            JointField::Qdd => JOINT_ACCELERATION_FIELD,
        }
    }
}

/// A column that a caller asked for and the trial does not have: its full name, for the
/// caller's message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MissingColumn(pub String);

impl fmt::Display for MissingColumn {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "trial has no column \"{}\"", self.0)
    }
}

impl std::error::Error for MissingColumn {}

/// The six columns of one IMU, borrowed from a [`Trial`](crate::io::Trial).
#[derive(Debug, Clone, Copy)]
pub struct ImuColumns<'a> {
    /// IMU name (the `<imu>` prefix).
    pub name: &'a str,
    /// Gyroscope x, y, z in the sensor frame, rad/s.
    pub gyr: [&'a [f64]; 3],
    /// Accelerometer (specific force) x, y, z in the sensor frame, m/s^2.
    pub acc: [&'a [f64]; 3],
}

impl ImuColumns<'_> {
    /// Gyroscope reading of sample `k` (panics if `k` is out of range, like slice indexing).
    pub fn gyr_at(&self, k: usize) -> [f64; 3] {
        [self.gyr[0][k], self.gyr[1][k], self.gyr[2][k]]
    }
    /// Accelerometer reading of sample `k` (panics if `k` is out of range, like slice indexing).
    pub fn acc_at(&self, k: usize) -> [f64; 3] {
        [self.acc[0][k], self.acc[1][k], self.acc[2][k]]
    }
    /// Whether any of the six readings of sample `k` is NaN (missing).
    pub fn missing_at(&self, k: usize) -> bool {
        self.gyr
            .iter()
            .chain(self.acc.iter())
            .any(|c| c[k].is_nan())
    }
}

/// The three columns of one optical marker (world frame, m; NaN when occluded).
#[derive(Debug, Clone, Copy)]
pub struct MarkerColumns<'a> {
    /// Marker name.
    pub name: &'a str,
    /// x, y, z.
    pub xyz: [&'a [f64]; 3],
}

impl MarkerColumns<'_> {
    /// Position at sample `k`, `None` if any coordinate is NaN (occluded). Panics if out of range.
    pub fn at(&self, k: usize) -> Option<[f64; 3]> {
        let p = [self.xyz[0][k], self.xyz[1][k], self.xyz[2][k]];
        p.iter().all(|v| !v.is_nan()).then_some(p)
    }
}

/// Ground truth of one joint: angle, velocity, generalized force, and acceleration if present.
#[derive(Debug, Clone, Copy)]
pub struct JointTruth<'a> {
    /// Joint name.
    pub name: &'a str,
    /// Angle, rad.
    pub q: &'a [f64],
    /// Velocity, rad/s.
    pub qd: &'a [f64],
    /// Generalized force (torque on the child link about the joint axis), N m.
    pub tau: &'a [f64],
    /// Acceleration, rad/s^2, where the file has `<joint>.qdd`.
    pub qdd: Option<&'a [f64]>,
}
