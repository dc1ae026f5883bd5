//! A vehicle's magnetometer in 3-D: the Earth's field with dip and
//! declination, roll and pitch, a 3-D hard iron and a soft-iron matrix,
//! tilt-sensor and reference noise, and disturbed stretches.
//!
//! Axes and angles follow [`crate::heading`]: body x forward, y right, z
//! down; the body reading is `S R^T n + b + noise`, where `n` is the Earth
//! field (north, east, down), `R = Rz(yaw) Ry(pitch) Rx(roll)`, `S` the
//! soft iron and `b` the hard iron. Field units are the Earth's horizontal
//! field.

use super::Rng;
use crate::angle::wrap_360;

/// The knobs of a vehicle scenario; [`VehicleConfig::car`] gives a car.
///
/// ```
/// use magcal::sim::{vehicle_draw, VehicleConfig};
/// let car = VehicleConfig::car(3.0, 0.125); // 3 deg of tilt, 12.5 % disturbed
/// let drawn = vehicle_draw(&car, 1);
/// assert_eq!(drawn.training.len(), car.samples);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleConfig {
    /// Training samples, in time order.
    pub samples: usize,
    /// Full turns the vehicle makes while they are taken.
    pub turns: f64,
    /// Inclination of the Earth's field, degrees (down positive).
    pub dip_deg: f64,
    /// Declination, degrees.
    pub declination_deg: f64,
    /// Horizontal hard iron, in horizontal-field units.
    pub hard_iron_ratio: f64,
    /// Vertical hard iron, in horizontal-field units.
    pub hard_iron_vertical: f64,
    /// Soft-iron matrix entries are `I + U(-soft_iron, soft_iron)`.
    pub soft_iron: f64,
    /// Amplitude of the roll and pitch motion, degrees.
    pub tilt_deg: f64,
    /// Standard deviation of the tilt sensor's error, degrees.
    pub tilt_noise_deg: f64,
    /// Standard deviation of each magnetometer axis' noise.
    pub noise_sd: f64,
    /// Standard deviation of the reference heading's noise, degrees.
    pub reference_noise_deg: f64,
    /// Fraction of the training samples hit by disturbances.
    pub disturbed_fraction: f64,
    /// Number of disturbance stretches.
    pub segments: usize,
    /// Disturbance magnitudes are uniform in `[0, disturbance_max)`.
    pub disturbance_max: f64,
    /// Amplitude of a field that follows the heading, in the body frame
    /// (`[cos 2 psi, sin 3 psi, 0]` times this): the vehicle's own
    /// electrics as they change with what it does, an effect no hard- and
    /// soft-iron model expresses. Zero in the stock scenarios.
    pub electrics: f64,
    /// A change of the hard iron (a device switched on), added from the
    /// sample at fraction `step_at` of the drive on, horizontal-field
    /// units, body axes. Zero in the stock scenarios.
    pub hard_iron_step: [f64; 3],
    /// Where in the drive the hard iron steps, 0 to 1 (beyond 1: never).
    pub step_at: f64,
    /// A slow drift of the hard iron (temperature), horizontal-field units,
    /// body axes: it grows linearly from zero at the start of the drive to
    /// this at its end. Zero in the stock scenarios.
    pub hard_iron_drift: [f64; 3],
}

impl VehicleConfig {
    /// A car: near level (`tilt_deg` of roll and pitch), hard iron three
    /// times the horizontal field, mild soft iron, two turns of 960
    /// samples, a compass noise of about one degree.
    pub fn car(tilt_deg: f64, disturbed_fraction: f64) -> Self {
        VehicleConfig {
            samples: 960,
            turns: 2.0,
            dip_deg: 66.0,
            declination_deg: -14.0,
            hard_iron_ratio: 3.0,
            hard_iron_vertical: 1.0,
            soft_iron: 0.1,
            tilt_deg,
            tilt_noise_deg: 0.0,
            noise_sd: 0.015,
            reference_noise_deg: 0.5,
            disturbed_fraction,
            segments: 12,
            disturbance_max: 0.6,
            electrics: 0.0,
            hard_iron_step: [0.0; 3],
            step_at: 2.0,
            hard_iron_drift: [0.0; 3],
        }
    }
}

impl VehicleConfig {
    /// A boat: rolling and pitching by up to 25 degrees, hard iron twice
    /// the horizontal field, stronger soft iron.
    pub fn boat(disturbed_fraction: f64) -> Self {
        VehicleConfig {
            tilt_deg: 25.0,
            hard_iron_ratio: 2.0,
            hard_iron_vertical: 1.5,
            soft_iron: 0.15,
            tilt_noise_deg: 0.2,
            ..Self::car(0.0, disturbed_fraction)
        }
    }

    /// A drone or a hand-held device: any attitude up to 60 degrees of
    /// roll and pitch, hard iron about the field's size.
    pub fn handheld(disturbed_fraction: f64) -> Self {
        VehicleConfig {
            tilt_deg: 60.0,
            hard_iron_ratio: 1.0,
            hard_iron_vertical: 0.8,
            soft_iron: 0.2,
            tilt_noise_deg: 0.2,
            ..Self::car(0.0, disturbed_fraction)
        }
    }
}

/// One reading of a vehicle scenario.
///
/// ```
/// use magcal::{Calibrator, Config};
/// use magcal::sim::{vehicle_draw, VehicleConfig};
/// let drawn = vehicle_draw(&VehicleConfig::car(3.0, 0.0), 1);
/// let mut cal = Calibrator::new(Config::default())?;
/// for s in &drawn.training {
///     cal.add_mag_sample(s.mag, s.roll_deg, s.pitch_deg, s.reference_deg)?;
/// }
/// cal.train()?;
/// let x = &drawn.test[0];
/// let h = cal.correct_mag(x.mag, x.roll_deg, x.pitch_deg)?;
/// assert!(magcal::wrap_180(h - x.true_deg).abs() < 2.0);
/// # Ok::<(), magcal::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleSample {
    /// Body-frame magnetometer reading.
    pub mag: [f64; 3],
    /// Roll as the tilt sensor measures it, degrees.
    pub roll_deg: f64,
    /// Pitch as the tilt sensor measures it, degrees.
    pub pitch_deg: f64,
    /// The reference heading (true heading plus its noise), degrees.
    pub reference_deg: f64,
    /// The true heading, degrees.
    pub true_deg: f64,
    /// Whether a disturbance hit the reading.
    pub disturbed: bool,
}

/// A drawn vehicle: its training samples and a noise-free test set.
///
/// ```
/// use magcal::sim::{vehicle_draw, VehicleConfig};
/// let drawn = vehicle_draw(&VehicleConfig::boat(0.125), 4);
/// assert!(!drawn.test.is_empty());
/// assert!(drawn.test.iter().all(|s| !s.disturbed));
/// ```
#[derive(Debug, Clone)]
pub struct VehicleScenario {
    /// Training samples, in time order.
    pub training: Vec<VehicleSample>,
    /// Noise-free, undisturbed readings at fresh headings and tilts.
    pub test: Vec<VehicleSample>,
}

/// The sensor a scenario draws.
pub(super) struct Sensor {
    /// Earth field, north-east-down.
    pub(super) n: [f64; 3],
    pub(super) soft: [[f64; 3]; 3],
    pub(super) hard: [f64; 3],
}

impl Sensor {
    /// The body-frame reading at `yaw_deg`, `roll_deg`, `pitch_deg` with
    /// `extra` added to the field before the soft iron.
    pub(super) fn reading(
        &self,
        yaw_deg: f64,
        roll_deg: f64,
        pitch_deg: f64,
        extra: [f64; 3],
    ) -> [f64; 3] {
        let (sy, cy) = yaw_deg.to_radians().sin_cos();
        let (sp, cp) = pitch_deg.to_radians().sin_cos();
        let (sr, cr) = roll_deg.to_radians().sin_cos();
        let n = self.n;
        // Rz^T n, then Ry^T, then Rx^T: the field in body axes.
        let a = [cy * n[0] + sy * n[1], -sy * n[0] + cy * n[1], n[2]];
        let b = [cp * a[0] - sp * a[2], a[1], sp * a[0] + cp * a[2]];
        let body = [b[0], cr * b[1] + sr * b[2], -sr * b[1] + cr * b[2]];
        let mut m = [0.0; 3];
        for r in 0..3 {
            m[r] = (0..3)
                .map(|c| self.soft[r][c] * (body[c] + extra[c]))
                .sum::<f64>()
                + self.hard[r];
        }
        m
    }
}

/// Draws a vehicle scenario: the sensor, `samples` training readings and
/// 720 test readings, reproducibly from `seed`.
pub fn vehicle_draw(cfg: &VehicleConfig, seed: u64) -> VehicleScenario {
    let mut rng = Rng::new(seed);
    let dec = cfg.declination_deg.to_radians();
    let v = cfg.dip_deg.to_radians().tan();
    let beta = rng.range(0.0, std::f64::consts::TAU);
    let mut soft = [[0.0; 3]; 3];
    for (r, row) in soft.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = f64::from(u8::from(r == c)) + rng.range(-cfg.soft_iron, cfg.soft_iron);
        }
    }
    let sensor = Sensor {
        n: [dec.cos(), dec.sin(), v],
        soft,
        hard: [
            cfg.hard_iron_ratio * beta.cos(),
            cfg.hard_iron_ratio * beta.sin(),
            cfg.hard_iron_vertical,
        ],
    };
    // Disturbed stretches, evenly spread, each a constant random field.
    let n = cfg.samples;
    let disturbed_len =
        ((cfg.disturbed_fraction * n as f64) / cfg.segments.max(1) as f64).round() as usize;
    let phases = [rng.range(0.0, 6.3), rng.range(0.0, 6.3)];
    let mut training = Vec::with_capacity(n);
    let mut extra = [0.0; 3];
    for i in 0..n {
        let segment_len = n / cfg.segments.max(1);
        let within = if segment_len > 0 { i % segment_len } else { 0 };
        let disturbed = disturbed_len > 0 && within < disturbed_len;
        if disturbed && within == 0 {
            let magnitude = rng.range(0.0, cfg.disturbance_max);
            let (a, e) = (rng.range(0.0, 6.3), rng.range(-1.5, 1.5));
            extra = [
                magnitude * e.cos() * a.cos(),
                magnitude * e.cos() * a.sin(),
                magnitude * e.sin(),
            ];
        }
        let t = i as f64 / n as f64;
        let yaw = wrap_360(360.0 * cfg.turns * t);
        let roll = cfg.tilt_deg * (std::f64::consts::TAU * 7.0 * t + phases[0]).sin();
        let pitch = cfg.tilt_deg * (std::f64::consts::TAU * 5.0 * t + phases[1]).sin();
        let mut own = electrics(cfg, yaw);
        if t >= cfg.step_at {
            // A hard iron of the sensor's own, through its soft iron as the
            // rest: the step adds to the field before it.
            for (o, b) in own.iter_mut().zip(cfg.hard_iron_step) {
                *o += b;
            }
        }
        for (o, d) in own.iter_mut().zip(cfg.hard_iron_drift) {
            *o += d * t;
        }
        if disturbed {
            for (o, e) in own.iter_mut().zip(extra) {
                *o += e;
            }
        }
        let mut mag = sensor.reading(yaw, roll, pitch, own);
        for x in mag.iter_mut() {
            *x += cfg.noise_sd * rng.normal();
        }
        training.push(VehicleSample {
            mag,
            roll_deg: roll + cfg.tilt_noise_deg * rng.normal(),
            pitch_deg: pitch + cfg.tilt_noise_deg * rng.normal(),
            reference_deg: wrap_360(yaw + cfg.reference_noise_deg * rng.normal()),
            true_deg: yaw,
            disturbed,
        });
    }
    let test = (0..720)
        .map(|k| {
            let yaw = k as f64 * 0.5 + 0.25;
            let roll = cfg.tilt_deg * rng.range(-1.0, 1.0);
            let pitch = cfg.tilt_deg * rng.range(-1.0, 1.0);
            VehicleSample {
                mag: sensor.reading(yaw, roll, pitch, electrics(cfg, yaw)),
                roll_deg: roll,
                pitch_deg: pitch,
                reference_deg: yaw,
                true_deg: yaw,
                disturbed: false,
            }
        })
        .collect();
    VehicleScenario { training, test }
}

/// The vehicle's own heading-dependent field ([`VehicleConfig::electrics`]).
fn electrics(cfg: &VehicleConfig, yaw_deg: f64) -> [f64; 3] {
    let psi = yaw_deg.to_radians();
    [
        cfg.electrics * (2.0 * psi).cos(),
        cfg.electrics * (3.0 * psi).sin(),
        0.0,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::heading::compass_heading;

    #[test]
    fn a_level_sensor_without_iron_reads_the_heading_minus_declination() {
        let cfg = VehicleConfig {
            hard_iron_ratio: 0.0,
            hard_iron_vertical: 0.0,
            soft_iron: 0.0,
            noise_sd: 0.0,
            ..VehicleConfig::car(5.0, 0.0)
        };
        let s = vehicle_draw(&cfg, 1);
        for x in &s.test {
            let h = compass_heading(x.mag, x.roll_deg, x.pitch_deg).unwrap();
            let err = crate::angle::wrap_180(h - (x.true_deg - cfg.declination_deg));
            assert!(err.abs() < 1e-9, "{err}");
        }
    }
}
