//! The per-sample-set estimator step of the replay binary.
//!
//! [`Stepper::step`] is the single entry point the replay loop calls for every sample
//! set. For now its body is a stand-in workload of the right kind: forward dynamics and
//! the IMU sensor model of a fixed 3-DoF leg model (hip, knee, ankle; one IMU per body)
//! at a fixed state, plus the residual against the measured IMU blocks (NaN blocks of
//! offline sensors are skipped, as the filter will). The IEKF
//! (`dynamocap_estimator::filter`) will replace the body; the signature stays.

use crate::hub::{flags, SampleSet};
use crate::link::EstimateFrame;
use dynamocap_estimator::dynamics::kinematics::LinkState;
use dynamocap_estimator::{
    BodyRef, Dual, DynamicsError, DynamicsModel, GenericModel, GenericScratch, ImuMount, Joint,
    JointKind, Mat3, Multibody, Vec3,
};

/// Degrees of freedom of the replay model.
pub const DOF: usize = 3;
/// IMUs of the replay model.
pub const MODEL_IMUS: usize = 3;
const NY: usize = 6 * MODEL_IMUS;
/// Derivative directions per dual pass (only primal evaluations are used so far).
const W: usize = 1;

const I3: Mat3<f32> = Mat3([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);

const fn segment(parent: BodyRef, offset: f32, mass: f32, length: f32) -> Joint<f32> {
    let i = mass * length * length / 12.0;
    Joint {
        parent,
        kind: JointKind::Revolute,
        rot_parent_joint: I3,
        r_parent_joint: Vec3([0.0, -offset, 0.0]),
        axis: Vec3([0.0, 0.0, 1.0]),
        mass,
        com: Vec3([0.0, -length / 2.0, 0.0]),
        inertia_com: Mat3([[i, 0.0, 0.0], [0.0, i * 0.1, 0.0], [0.0, 0.0, i]]),
    }
}

static JOINTS: [Joint<f32>; DOF] = [
    segment(BodyRef::Root, 0.0, 7.0, 0.42),
    segment(BodyRef::Joint(0), 0.42, 3.5, 0.40),
    segment(BodyRef::Joint(1), 0.40, 1.0, 0.20),
];

const fn imu(body: usize, down: f32) -> ImuMount<f32> {
    ImuMount {
        body: BodyRef::Joint(body),
        r_link_sensor: Vec3([0.05, -down, 0.0]),
        rot_link_sensor: I3,
    }
}

static IMUS: [ImuMount<f32>; MODEL_IMUS] = [imu(0, 0.2), imu(1, 0.2), imu(2, 0.05)];

/// The replay model.
pub fn model() -> Multibody<'static, f32> {
    Multibody {
        joints: &JOINTS,
        imus: &IMUS,
        markers: &[],
        gravity: Vec3([0.0, -9.81, 0.0]),
    }
}

const fn fnv1a(bytes: &[u8]) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    let mut i = 0;
    while i < bytes.len() {
        h ^= bytes[i] as u32;
        h = h.wrapping_mul(0x0100_0193);
        i += 1;
    }
    h
}

/// Identifies the replay model in [`EstimateFrame::model_hash`].
pub const MODEL_HASH: u32 = fnv1a(b"dynamocap replay leg 3dof v1");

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
    pub t: f32,
    /// Mask of IMUs that delivered data.
    pub online: u8,
    /// Joint positions.
    pub q: [f32; DOF],
    /// Joint velocities.
    pub qd: [f32; DOF],
    /// Joint torques.
    pub tau: [f32; DOF],
    /// Joint accelerations from the forward dynamics.
    pub qdd: [f32; DOF],
    /// RMS of the IMU residuals over the blocks used.
    pub residual_rms: f32,
    /// Number of 3-vector blocks used (offline sensors' NaN blocks are skipped).
    pub blocks_used: u8,
    /// Set if the model evaluation failed.
    pub error: Option<DynamicsError>,
    /// Checksum over qdd, the predicted and the measured sensor values.
    pub checksum: u32,
}

impl StepOutput {
    /// The link frame for this step.
    pub fn to_frame(&self) -> EstimateFrame {
        let v = |a: &[f32; DOF]| {
            let mut out = heapless::Vec::new();
            for &x in a {
                let _ = out.push(x); // DOF <= MAX_DOF, never fails
            }
            out
        };
        EstimateFrame {
            model_hash: MODEL_HASH,
            seq: self.seq,
            t: self.t,
            health: self.online,
            q: v(&self.q),
            qd: v(&self.qd),
            tau: v(&self.tau),
        }
    }
}

/// The estimator state and the model's scratch storage (no heap, about 1 KB).
pub struct Stepper {
    links: [LinkState<f32>; DOF],
    dual_links: [LinkState<Dual<f32, W>>; DOF],
    dual_vec: [Dual<f32, W>; 4 * DOF + NY],
    vec: [f32; 3 * DOF],
    mat: [f32; DOF * DOF],
    q: [f32; DOF],
    qd: [f32; DOF],
    tau: [f32; DOF],
}

impl Default for Stepper {
    fn default() -> Self {
        Self::new()
    }
}

impl Stepper {
    /// The fixed state the stand-in workload evaluates.
    pub fn new() -> Self {
        let dz = Dual {
            re: 0.0,
            eps: [0.0; W],
        };
        Stepper {
            links: [LinkState::new(); DOF],
            dual_links: [LinkState::new(); DOF],
            dual_vec: [dz; 4 * DOF + NY],
            vec: [0.0; 3 * DOF],
            mat: [0.0; DOF * DOF],
            q: [0.3, -0.6, 0.2],
            qd: [0.5, -0.2, 0.1],
            tau: [10.0, 5.0, 1.0],
        }
    }

    /// One estimator step on one sample set.
    pub fn step<const N: usize>(&mut self, set: &SampleSet<N>) -> StepOutput {
        let mut out = StepOutput {
            seq: set.seq,
            t: (set.t_us as f64 * 1e-6) as f32,
            online: set.online_mask() as u8,
            q: self.q,
            qd: self.qd,
            tau: self.tau,
            qdd: [0.0; DOF],
            residual_rms: 0.0,
            blocks_used: 0,
            error: None,
            checksum: 0,
        };
        let mut y = [0.0f32; NY];
        let scratch = GenericScratch {
            links: &mut self.links,
            dual_links: &mut self.dual_links,
            dual_vec: &mut self.dual_vec,
            vec: &mut self.vec,
            mat: &mut self.mat,
        };
        let r = GenericModel::<f32, W>::new(model(), scratch).and_then(|mut m| {
            m.forward_dynamics(&self.q, &self.qd, &self.tau, &mut out.qdd)?;
            m.sensors(&self.q, &self.qd, &out.qdd, &mut y)
        });
        out.error = r.err();
        let mut ck = Checksum::NEW;
        ck.word(set.seq);
        let mut sum = 0.0f32;
        for k in 0..N.min(MODEL_IMUS) {
            let s = &set.samples[k];
            ck.word(u32::from(set.flags[k]));
            for (b, meas) in [s.gyro, s.acc].iter().enumerate() {
                let pred = &y[6 * k + 3 * b..6 * k + 3 * b + 3];
                if set.flags[k] & flags::OFFLINE != 0 || meas.iter().any(|v| v.is_nan()) {
                    continue;
                }
                out.blocks_used += 1;
                for i in 0..3 {
                    let e = meas[i] - pred[i];
                    sum += e * e;
                    ck.f32(meas[i]);
                }
            }
        }
        for v in out.qdd.iter().chain(y.iter()) {
            ck.f32(*v);
        }
        if out.blocks_used > 0 {
            out.residual_rms = libm::sqrtf(sum / (3.0 * f32::from(out.blocks_used)));
        }
        out.checksum = ck.0;
        out
    }
}
