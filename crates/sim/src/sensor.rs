//! The wrist F/T sensor model: what the sensor reads, in its own frame, for an external wrench
//! at the end-effector, with the tool's own weight, a bias, Gaussian noise and quantization,
//! seeded and deterministic.

use dq::{PureDualQuat, UnitDualQuat, Vec3};

/// A small, fast, deterministic generator (SplitMix64), with Gaussian samples by Box-Muller.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    /// A generator from a seed; the same seed gives the same sequence.
    #[must_use]
    pub fn new(seed: u64) -> Rng {
        Rng {
            state: seed,
            spare: None,
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `(0, 1]`.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let a = 2.0 * core::f64::consts::PI * u2;
        self.spare = Some(r * a.sin());
        r * a.cos()
    }
}

/// The sensor's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct FtSensorParams {
    /// The sensor frame in the end-effector (flange) frame, `x^eff_s`.
    pub sensor_in_flange: UnitDualQuat,
    /// The tool's mass (kg), zero for no tool.
    pub tool_mass: f64,
    /// The tool's centre of mass in the sensor frame (m).
    pub tool_com: Vec3,
    /// The sensor's bias, vec6 `[f; m]` (N, N m).
    pub bias: [f64; 6],
    /// The standard deviation of the Gaussian noise per channel.
    pub noise_std: [f64; 6],
    /// The quantization step per channel (0: none) (ATI Mini45: about 1/16 N, 1/752 N m).
    pub resolution: [f64; 6],
    /// The noise seed.
    pub seed: u64,
}

/// The sensor.
#[derive(Clone, Debug)]
pub struct FtSensor {
    params: FtSensorParams,
    rng: Rng,
}

impl FtSensor {
    /// A sensor with its noise generator seeded.
    #[must_use]
    pub fn new(params: FtSensorParams) -> FtSensor {
        let rng = Rng::new(params.seed);
        FtSensor { params, rng }
    }

    /// The noise-free reading, vec6 `[f; m]` in the sensor frame with moments about its origin:
    /// the external wrench `external` (reference frame, acting at the end-effector point) plus
    /// the tool's weight `tool_mass gravity` at its centre of mass, plus the bias.
    #[must_use]
    pub fn ideal(&self, x_eff: &UnitDualQuat, external: &PureDualQuat, gravity: &Vec3) -> [f64; 6] {
        let x_s = *x_eff * self.params.sensor_in_flange;
        let r_s = x_s.rotation();
        let r_inv = r_s.inverse();
        // the external wrench: moment about the sensor origin, then in the sensor frame
        let lever = x_eff.translation() - x_s.translation();
        let f_w = external.primary;
        let m_w = external.dual + lever.cross(&f_w);
        let mut f = r_inv.rotate(&f_w);
        let mut m = r_inv.rotate(&m_w);
        // the tool's weight, at its centre of mass in the sensor frame
        let w_t = r_inv.rotate(&(gravity * self.params.tool_mass));
        f += w_t;
        m += self.params.tool_com.cross(&w_t);
        let b = self.params.bias;
        [
            f[0] + b[0],
            f[1] + b[1],
            f[2] + b[2],
            m[0] + b[3],
            m[1] + b[4],
            m[2] + b[5],
        ]
    }

    /// One reading: [`FtSensor::ideal`] with noise and quantization.
    pub fn read(
        &mut self,
        x_eff: &UnitDualQuat,
        external: &PureDualQuat,
        gravity: &Vec3,
    ) -> [f64; 6] {
        let mut w = self.ideal(x_eff, external, gravity);
        for (k, v) in w.iter_mut().enumerate() {
            *v += self.params.noise_std[k] * self.rng.normal();
            let q = self.params.resolution[k];
            if q > 0.0 {
                *v = (*v / q).round() * q;
            }
        }
        w
    }
}
