//! The per-sample-set estimator step: the iterated EKF of `dynamocap-estimator` over the
//! model generated at build time (see `build.rs`: `DYNAMOCAP_REPLAY_MODEL_DIR`, default
//! `models/arm6`), in f32.
//!
//! [`Stepper::step`] is the single entry point the loops call for every sample set: the
//! hub's gyro and accelerometer readings become the filter's measurement blocks (a block
//! is NaN, so the filter skips it, when its sensor is offline or read at full scale), one
//! [`Iekf::step`] runs, and the estimate comes back as a [`StepOutput`] with a checksum
//! over the bits of the state, so host and target runs can be compared bit for bit.
//!
//! This is plain library code: the same inputs give the same f32 bits on the host (tests)
//! and on the Cortex-M4F (Rust does not contract or reassociate float arithmetic, and
//! `libm` is the same pure-Rust code on both).

use crate::hub::{flags, SampleSet};
use crate::link::EstimateFrame;
use dynamocap_estimator::filter::FilterError;
use dynamocap_estimator::{BlockStatus, DynamicsModel, Iekf, Measurements, StepDiagnostics};

/// The generated model code (`OUT_DIR/replay_model.rs`, module `replay_model`). Lints
/// that straight-line generated code trips (`x - x` terms the generator does not fold,
/// NaN-aware `!(a > b)` tests) are allowed here.
#[allow(clippy::eq_op, clippy::neg_cmp_op_on_partial_ord)]
pub mod model {
    include!(concat!(env!("OUT_DIR"), "/replay_model.rs"));
}

/// The build-time filter configuration and initial state (see [`crate::replay_config`]).
pub use crate::replay_config as config;
pub use crate::replay_config::{ZeroTorque, BUFFER_LEN, DIMS, DOF, MODEL_HASH};

/// Measurement blocks of the filter (one status each).
pub const BLOCK_COUNT: usize = DIMS.block_count();

/// The filter's storage, e.g. one static: its scalars and its block statuses.
pub struct Storage {
    /// Vectors and matrices ([`BUFFER_LEN`] f32).
    pub scalars: [f32; BUFFER_LEN],
    /// Status of each measurement block in the last step.
    pub blocks: [BlockStatus; BLOCK_COUNT],
}

impl Storage {
    /// Zeroed scalars, every block absent (a `const fn`, for statics).
    pub const fn new() -> Self {
        Storage {
            scalars: [0.0; BUFFER_LEN],
            blocks: [BlockStatus::Absent; BLOCK_COUNT],
        }
    }
}

impl Default for Storage {
    fn default() -> Self {
        Self::new()
    }
}
/// The estimator's model.
pub use model::replay_model::ReplayModel;

/// IMUs of the model.
pub const MODEL_IMUS: usize = DIMS.imus;

/// FNV-1a accumulation of 32-bit words (the per-step checksum).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Checksum(pub u32);

impl Checksum {
    /// The FNV-1a offset basis.
    pub const NEW: Checksum = Checksum(0x811c_9dc5);
    /// Mixes in one word (little-endian bytes).
    pub fn word(&mut self, w: u32) {
        for b in w.to_le_bytes() {
            self.0 ^= u32::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0193);
        }
    }
    /// Mixes in the bits of an `f32`.
    pub fn f32(&mut self, x: f32) {
        self.word(x.to_bits());
    }
}

/// What one step produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput {
    /// Sequence number of the sample set.
    pub seq: u32,
    /// Time of the sample set, s.
    pub t: f64,
    /// Mask of IMUs that delivered data (bit i = sensor i of the set).
    pub online: u8,
    /// Joint positions.
    pub q: [f32; DOF],
    /// Joint velocities.
    pub qd: [f32; DOF],
    /// Joint torques.
    pub tau: [f32; DOF],
    /// The filter's diagnostics of this step (health bits in
    /// `dynamocap_estimator::filter::health`).
    pub diag: StepDiagnostics<f32>,
    /// Set if the step was refused (a dimension error; never for data problems).
    pub error: Option<FilterError>,
    /// FNV-1a over the sequence number, the bits of the whole state after the step, the
    /// health bits and the posterior cost.
    pub checksum: u32,
}

impl StepOutput {
    /// The link frame for this step (`health` = the mask of online IMUs, `filter_health` =
    /// the step's health flags).
    pub fn to_frame(&self) -> EstimateFrame {
        let v = |a: &[f32; DOF]| {
            let mut out = heapless::Vec::new();
            for &x in a {
                let _ = out.push(x); // DOF <= MAX_DOF (checked by build.rs), never fails
            }
            out
        };
        EstimateFrame {
            model_hash: MODEL_HASH,
            seq: self.seq,
            t: self.t as f32,
            health: self.online,
            filter_health: self.diag.health,
            q: v(&self.q),
            qd: v(&self.qd),
            tau: v(&self.tau),
        }
    }
}

/// The estimator: the filter over the generated model plus the measurement arrays. All
/// matrices live in the caller's [`Storage`] (e.g. a static); the
/// struct itself is small. `M` is the generated [`ReplayModel`] except in profiling
/// builds, which wrap it.
pub struct Stepper<'a, M: DynamicsModel<f32> = ReplayModel> {
    filter: Iekf<'a, f32, M>,
    gyro: [[f32; 3]; MODEL_IMUS],
    acc: [[f32; 3]; MODEL_IMUS],
    zero_torque: [bool; DOF],
}

impl<'a> Stepper<'a, ReplayModel> {
    /// The filter at the build-time initial state ([`config::X0`]) with the build-time
    /// configuration and per-IMU noise, in `storage`.
    pub fn new(storage: &'a mut Storage) -> Result<Self, FilterError> {
        Self::with_model(ReplayModel, storage)
    }
}

impl<'a, M: DynamicsModel<f32>> Stepper<'a, M> {
    /// As [`Stepper::new`] over another model of the same dimensions (e.g. the generated
    /// model wrapped for profiling).
    pub fn with_model(model: M, storage: &'a mut Storage) -> Result<Self, FilterError> {
        let mut filter = Iekf::new(
            model,
            DIMS,
            config::filter_config(),
            &mut storage.scalars,
            &mut storage.blocks,
            &config::X0,
        )?;
        for (k, [g, a]) in config::IMU_NOISE.iter().enumerate() {
            filter.set_imu_noise(k, *g, *a);
        }
        // as the host's setup: the monitor's plausibility check against the URDF limits
        for (j, (lo, hi)) in config::JOINT_LIMITS.iter().enumerate() {
            if lo.is_finite() && hi.is_finite() {
                filter.set_joint_limits(j, *lo, *hi);
            }
        }
        Ok(Stepper {
            filter,
            gyro: [[f32::NAN; 3]; MODEL_IMUS],
            acc: [[f32::NAN; 3]; MODEL_IMUS],
            zero_torque: [false; DOF],
        })
    }

    /// The filter (state, covariance, counters).
    pub fn filter(&self) -> &Iekf<'a, f32, M> {
        &self.filter
    }

    /// One estimator step on one sample set. Sensor `i` of the set is model IMU `i`;
    /// model IMUs beyond `N` are absent (NaN blocks).
    pub fn step<const N: usize>(&mut self, set: &SampleSet<N>) -> StepOutput {
        for k in 0..MODEL_IMUS {
            let (g, a) = match (set.samples.get(k), set.flags.get(k)) {
                (Some(s), Some(&f)) if f & flags::OFFLINE == 0 => (
                    if f & flags::GYRO_SATURATED == 0 {
                        s.gyro
                    } else {
                        [f32::NAN; 3]
                    },
                    if f & flags::ACC_SATURATED == 0 {
                        s.acc
                    } else {
                        [f32::NAN; 3]
                    },
                ),
                _ => ([f32::NAN; 3], [f32::NAN; 3]),
            };
            self.gyro[k] = g;
            self.acc[k] = a;
        }
        let t = set.t_us as f64 * 1e-6;
        let zt: &[bool] = match config::ZERO_TORQUE {
            ZeroTorque::Never => &[],
            ZeroTorque::Always => {
                self.zero_torque = [true; DOF];
                &self.zero_torque
            }
            ZeroTorque::Window(from, to) => {
                self.zero_torque = [t >= from && t <= to; DOF];
                &self.zero_torque
            }
        };
        let meas = Measurements {
            gyro: if config::USE_GYRO { &self.gyro } else { &[] },
            acc: if config::USE_ACC { &self.acc } else { &[] },
            markers: &[],
            encoders: &[],
            zero_torque: zt,
        };
        let r = self.filter.step(t, &meas);
        let x = self.filter.state();
        let mut out = StepOutput {
            seq: set.seq,
            t,
            online: set.online_mask() as u8,
            q: [0.0; DOF],
            qd: [0.0; DOF],
            tau: [0.0; DOF],
            diag: StepDiagnostics::default(),
            error: None,
            checksum: 0,
        };
        out.q.copy_from_slice(&x[..DOF]);
        out.qd.copy_from_slice(&x[DOF..2 * DOF]);
        out.tau.copy_from_slice(&x[2 * DOF..3 * DOF]);
        match r {
            Ok(d) => out.diag = d,
            Err(e) => out.error = Some(e),
        }
        let mut ck = Checksum::NEW;
        ck.word(set.seq);
        for v in x {
            ck.f32(*v);
        }
        ck.word(u32::from(out.diag.health));
        ck.f32(out.diag.cost_after);
        out.checksum = ck.0;
        out
    }
}
