//! The simulator's random numbers: xoshiro256** seeded through SplitMix64, normals by
//! Box-Muller, in independent streams per purpose (see [`crate::simulate`]).

/// xoshiro256** (Blackman & Vigna), seeded by SplitMix64; normals by Box-Muller.
#[derive(Clone, Debug)]
pub(crate) struct Rng {
    s: [u64; 4],
    spare: Option<f64>,
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Stream purposes (combined with the seed and an index into an independent generator).
#[derive(Clone, Copy)]
pub(crate) enum Stream {
    /// The motion's reference or pose, and the torque walk.
    Motion = 1,
    /// Per IMU: its fixed errors.
    ImuParams = 2,
    /// Per IMU: its noise and bias walks.
    ImuNoise = 3,
    /// Per IMU: its dropped samples.
    Drop = 4,
    /// Per marker: its noise.
    Marker = 5,
    /// The time-stamp jitter.
    Time = 6,
    /// Per IMU: its random true mounting (`--skin random-mount`).
    Mount = 7,
}

impl Rng {
    /// The generator of `stream` number `index` for `seed`.
    pub(crate) fn new(seed: u64, stream: Stream, index: u64) -> Self {
        let mut x = seed
            ^ (stream as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)
            ^ index.wrapping_mul(0x8CB9_2BA7_2F3D_8DD7);
        // decorrelate nearby seeds before filling the state
        let _ = splitmix64(&mut x);
        let s = [
            splitmix64(&mut x),
            splitmix64(&mut x),
            splitmix64(&mut x),
            splitmix64(&mut x),
        ];
        Rng { s, spare: None }
    }

    fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in (0, 1].
    pub(crate) fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in (lo, hi].
    pub(crate) fn uniform_in(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal.
    pub(crate) fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_is_deterministic_and_normal() {
        let mut a = Rng::new(7, Stream::ImuNoise, 3);
        let mut b = Rng::new(7, Stream::ImuNoise, 3);
        let mut c = Rng::new(7, Stream::ImuNoise, 4);
        let xs: Vec<f64> = (0..20000).map(|_| a.normal()).collect();
        let ys: Vec<f64> = (0..20000).map(|_| b.normal()).collect();
        assert_eq!(xs, ys);
        assert_ne!(xs[0], c.normal());
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.03, "var {var}");
    }

    #[test]
    fn uniform_in_open_closed_unit_interval() {
        let mut r = Rng::new(0, Stream::Drop, 0);
        for _ in 0..10000 {
            let u = r.uniform();
            assert!(u > 0.0 && u <= 1.0);
        }
    }
}
