//! The paper's simulation protocol (section 4), seeded, for tests, examples
//! and benchmarks.
//!
//! A 2-D unit horizontal reference field is turned through 360 degrees; each
//! axis is measured as `scale factor * field + bias + noise`; twelve
//! disturbance segments, evenly spread over the data, add a constant random
//! field of magnitude below 0.6 to runs of contiguous samples; the compass
//! heading is eq. (2) of the measurement plus a declination. Draws follow the
//! paper's tables: biases in [-0.6, 0.6], scale factors in [1, 2],
//! declination in [-20, 20] degrees, 960 samples.

use crate::angle::wrap_360;
pub use crate::rng::Rng;
pub use currents::{
    currents_draw, CurrentProfile, CurrentSample, CurrentsConfig, CurrentsScenario,
};
pub use drive::{drive_draw, largest_gap_deg, Drive, DriveConfig, DriveSample, Route};
pub use vehicle::{vehicle_draw, VehicleConfig, VehicleSample, VehicleScenario};

mod currents;
mod drive;
mod vehicle;

/// A compass's errors (biases and scale factors relative to the horizontal
/// field's magnitude), as the columns of the paper's tables.
///
/// ```
/// use magcal::sim::{paper_draw, SimConfig};
/// let draw = paper_draw(&SimConfig::paper(0.125), 1);
/// let e = draw.errors;
/// assert!(e.bias_x.abs() <= 0.6 && (1.0..=2.0).contains(&e.sf_x));
/// assert!(e.declination_deg.abs() <= 20.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorErrors {
    /// Hard-iron bias on the x axis.
    pub bias_x: f64,
    /// Hard-iron bias on the y axis.
    pub bias_y: f64,
    /// Scale factor on the x axis.
    pub sf_x: f64,
    /// Scale factor on the y axis.
    pub sf_y: f64,
    /// Declination added to the compass heading, degrees.
    pub declination_deg: f64,
}

/// The protocol's knobs; [`SimConfig::paper`] gives the paper's.
///
/// ```
/// use magcal::sim::{paper_draw, SimConfig};
/// let cfg = SimConfig::paper(0.25); // a quarter of the samples disturbed
/// assert_eq!(cfg.samples, 960);
/// let draw = paper_draw(&cfg, 3);
/// let disturbed = draw.training.iter().filter(|s| s.disturbed).count();
/// assert!((200..=280).contains(&disturbed));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Training samples, evenly spaced over 360 degrees of true heading.
    pub samples: usize,
    /// Fraction of the training samples hit by disturbances.
    pub disturbed_fraction: f64,
    /// Number of disturbance segments.
    pub segments: usize,
    /// Standard deviation of the per-axis measurement noise.
    pub noise_sd: f64,
    /// Disturbance magnitudes are uniform in `[0, disturbance_max)`.
    pub disturbance_max: f64,
    /// Biases are uniform in `[-bias_max, bias_max]`.
    pub bias_max: f64,
    /// Scale factors are uniform in `[sf_min, sf_max]`.
    pub sf_min: f64,
    /// See `sf_min`.
    pub sf_max: f64,
    /// Declinations are uniform in `[-declination_max_deg, declination_max_deg]`.
    pub declination_max_deg: f64,
    /// The true headings the training samples are taken at, in time order.
    pub pattern: HeadingPattern,
    /// Standard deviation of the reference heading's own noise, degrees.
    pub reference_noise_deg: f64,
    /// The reference heading lags the truth by this many samples.
    pub reference_lag_samples: usize,
    /// If set, the drawn biases are scaled so that the hard iron is this
    /// many times the (scale-factored) field: above 1 the field locus no
    /// longer encloses the origin and the compass heading covers only part
    /// of the circle.
    pub hard_iron_ratio: Option<f64>,
}

/// How the vehicle turns while training samples are taken.
///
/// ```
/// use magcal::sim::HeadingPattern;
/// let sweep = HeadingPattern::Sweep;
/// assert_eq!(sweep.heading(0, 4), 0.0);
/// assert_eq!(sweep.heading(2, 4), 180.0);
/// let gap = HeadingPattern::Gap { start_deg: 90.0, width_deg: 90.0 };
/// assert!((0..100).map(|i| gap.heading(i, 100)).all(|h| !(90.0..180.0).contains(&h)));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeadingPattern {
    /// One even turn through 360 degrees (the paper's set-up).
    Sweep,
    /// One even turn that skips `width_deg` degrees from `start_deg`.
    Gap {
        /// Where the missing stretch starts, degrees.
        start_deg: f64,
        /// How wide it is, degrees.
        width_deg: f64,
    },
    /// A car driving `laps` rectangles in a parking lot: long straight legs
    /// at four headings (wandering by a couple of degrees) and quick 90
    /// degree turns with few samples (`turn_fraction` of each leg).
    Rectangle {
        /// Rectangles driven.
        laps: usize,
        /// Fraction of each leg's samples spent turning.
        turn_fraction: f64,
    },
}

impl HeadingPattern {
    /// True heading of sample `i` of `n`, degrees.
    pub fn heading(&self, i: usize, n: usize) -> f64 {
        let u = i as f64 / n as f64;
        match *self {
            HeadingPattern::Sweep => 360.0 * u,
            HeadingPattern::Gap {
                start_deg,
                width_deg,
            } => wrap_360(start_deg + width_deg + u * (360.0 - width_deg)),
            HeadingPattern::Rectangle {
                laps,
                turn_fraction,
            } => {
                let legs = 4 * laps.max(1);
                let leg = (u * legs as f64).min(legs as f64 - 1e-9);
                let (k, within) = (leg.floor(), leg.fract());
                let base = 90.0 * k + 17.0;
                let straight = 1.0 - turn_fraction;
                if within < straight {
                    base + 2.0 * (std::f64::consts::TAU * within / straight * 1.5).sin()
                } else {
                    base + 90.0 * (within - straight) / turn_fraction
                }
            }
        }
    }
}

impl SimConfig {
    /// The paper's set-up with the given disturbed fraction (0.0625, 0.125
    /// or 0.25 in its tables).
    pub fn paper(disturbed_fraction: f64) -> Self {
        SimConfig {
            samples: 960,
            disturbed_fraction,
            segments: 12,
            noise_sd: 0.035,
            disturbance_max: 0.6,
            bias_max: 0.6,
            sf_min: 1.0,
            sf_max: 2.0,
            declination_max_deg: 20.0,
            pattern: HeadingPattern::Sweep,
            reference_noise_deg: 0.0,
            reference_lag_samples: 0,
            hard_iron_ratio: None,
        }
    }

    /// The cases beyond the paper's set-up that `examples/paper_tables` runs
    /// and `tests/harder_cases.rs` checks, each with a label: 40 % of the
    /// data disturbed, biases up to 0.9 of the field, scale factors up to 3,
    /// 96 samples, a car driving rectangles, a 60-degree coverage gap, a
    /// noisy and lagging reference, a hard iron stronger than the field.
    pub fn harder_cases() -> Vec<(&'static str, SimConfig)> {
        let base = SimConfig::paper(0.125);
        vec![
            ("40 % disturbed", SimConfig::paper(0.40)),
            (
                "biases up to 0.9 of the field",
                SimConfig {
                    bias_max: 0.9,
                    ..base.clone()
                },
            ),
            (
                "scale factors up to 3",
                SimConfig {
                    sf_max: 3.0,
                    ..base.clone()
                },
            ),
            (
                "96 training samples",
                SimConfig {
                    samples: 96,
                    ..base.clone()
                },
            ),
            (
                "car driving rectangles (few samples in turns)",
                SimConfig {
                    pattern: HeadingPattern::Rectangle {
                        laps: 2,
                        turn_fraction: 0.08,
                    },
                    ..base.clone()
                },
            ),
            (
                "a 60-degree gap in coverage",
                SimConfig {
                    pattern: HeadingPattern::Gap {
                        start_deg: 100.0,
                        width_deg: 60.0,
                    },
                    ..base.clone()
                },
            ),
            (
                "reference noise 2 deg and a lag of 3 samples",
                SimConfig {
                    reference_noise_deg: 2.0,
                    reference_lag_samples: 3,
                    ..base.clone()
                },
            ),
            (
                "hard iron 1.2 times the field",
                SimConfig {
                    hard_iron_ratio: Some(1.2),
                    ..base.clone()
                },
            ),
        ]
    }
}

/// One simulated reading.
///
/// ```
/// use magcal::sim::{paper_draw, SimConfig};
/// let s = paper_draw(&SimConfig::paper(0.0), 1).training[100];
/// // Undisturbed, with no reference noise configured: the reference is the truth.
/// assert!(!s.disturbed);
/// assert!((s.reference_deg - s.true_deg).abs() < 1e-9);
/// assert!((0.0..360.0).contains(&s.compass_deg));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSample {
    /// True heading, degrees.
    pub true_deg: f64,
    /// What the reference (GPS/INS) says: the true heading, late by the
    /// configured lag and with its noise. Train on this.
    pub reference_deg: f64,
    /// Compass heading from the measured field plus declination, degrees.
    pub compass_deg: f64,
    /// The measured horizontal field `[MxH, MyH]`.
    pub field: [f64; 2],
    /// Whether a disturbance acted on this sample.
    pub disturbed: bool,
}

/// A draw: the sensor's errors and its disturbed training set.
///
/// ```
/// use magcal::sim::{paper_draw, SimConfig};
/// let draw = paper_draw(&SimConfig::paper(0.125), 2);
/// assert_eq!(draw.training.len(), 960);
/// assert!(draw.errors.sf_y >= 1.0);
/// ```
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The compass's errors.
    pub errors: SensorErrors,
    /// Training samples in sweep order.
    pub training: Vec<SimSample>,
}

impl SensorErrors {
    /// Draws errors from the configured ranges.
    pub fn draw(cfg: &SimConfig, rng: &mut Rng) -> Self {
        SensorErrors {
            bias_x: rng.range(-cfg.bias_max, cfg.bias_max),
            bias_y: rng.range(-cfg.bias_max, cfg.bias_max),
            sf_x: rng.range(cfg.sf_min, cfg.sf_max),
            sf_y: rng.range(cfg.sf_min, cfg.sf_max),
            declination_deg: rng.range(-cfg.declination_max_deg, cfg.declination_max_deg),
        }
    }

    /// Measured horizontal field at a true heading, plus an extra field
    /// (noise and disturbance) on top (eq. 3 and 4).
    pub fn measure(&self, true_deg: f64, extra: [f64; 2]) -> [f64; 2] {
        let (s, c) = true_deg.to_radians().sin_cos();
        // Body-frame unit field at heading psi: (cos psi, -sin psi).
        [
            self.sf_x * c + self.bias_x + extra[0],
            self.sf_y * -s + self.bias_y + extra[1],
        ]
    }

    /// Compass heading of a measured field: eq. (2) plus declination.
    pub fn compass_of(&self, field: [f64; 2]) -> f64 {
        wrap_360((-field[1]).atan2(field[0]).to_degrees() + self.declination_deg)
    }

    /// The exact, noise-free inverse: the true heading a compass heading
    /// belongs to (`None` if the bias is so large that none or two do).
    /// A perfect calibration applies this.
    pub fn true_heading_of(&self, compass_deg: f64) -> Option<f64> {
        let (s, c) = (compass_deg - self.declination_deg).to_radians().sin_cos();
        let p = [c / self.sf_x, -s / self.sf_y];
        let q = [self.bias_x / self.sf_x, self.bias_y / self.sf_y];
        let pp = p[0] * p[0] + p[1] * p[1];
        let pq = p[0] * q[0] + p[1] * q[1];
        let qq = q[0] * q[0] + q[1] * q[1];
        if qq >= 1.0 {
            return None;
        }
        let k = (pq + (pq * pq - pp * (qq - 1.0)).sqrt()) / pp;
        let e = [k * p[0] - q[0], k * p[1] - q[1]];
        Some(wrap_360((-e[1]).atan2(e[0]).to_degrees()))
    }

    /// RMS (degrees) of the best least-squares harmonic series of `order`
    /// to this sensor's exact correction over the circle: what truncating
    /// the series costs even without noise or disturbances (large
    /// scale-factor ratios need high harmonics). NaN where the compass
    /// heading does not determine the true heading, or `order` is not 1..=32.
    pub fn truncation_floor_deg(&self, order: usize) -> f64 {
        let n = 3600;
        let (mut cos, mut sin, mut target) = (vec![], vec![], vec![]);
        for k in 0..n {
            let c = k as f64 * 0.1;
            let Some(t) = self.true_heading_of(c) else {
                return f64::NAN;
            };
            cos.push(c.to_radians().cos());
            sin.push(c.to_radians().sin());
            target.push(crate::angle::wrap_180(t - c).to_radians());
        }
        if !(1..=32).contains(&order) {
            return f64::NAN;
        }
        let Some(fit) = crate::models::fit_series(&cos, &sin, &target, &vec![1.0; n], order) else {
            return f64::NAN;
        };
        let sq: f64 = (0..n)
            .map(|i| (target[i] - fit.eval(cos[i], sin[i])).powi(2))
            .sum();
        (sq / n as f64).sqrt().to_degrees()
    }
}

/// One draw of the paper's protocol: errors from `cfg`, a sweep of
/// `cfg.samples` true headings, noise, and disturbance segments.
pub fn paper_draw(cfg: &SimConfig, seed: u64) -> Scenario {
    let mut rng = Rng::new(seed);
    let mut errors = SensorErrors::draw(cfg, &mut rng);
    if let Some(ratio) = cfg.hard_iron_ratio {
        let k = ratio / (errors.bias_x / errors.sf_x).hypot(errors.bias_y / errors.sf_y);
        errors.bias_x *= k;
        errors.bias_y *= k;
    }
    training_draw(errors, cfg, &mut rng)
}

/// A training set for given sensor errors: the protocol of [`paper_draw`]
/// without drawing the errors (the paper's figures use fixed ones).
pub fn draw_with(errors: SensorErrors, cfg: &SimConfig, seed: u64) -> Scenario {
    training_draw(errors, cfg, &mut Rng::new(seed))
}

fn training_draw(errors: SensorErrors, cfg: &SimConfig, rng: &mut Rng) -> Scenario {
    let n = cfg.samples;
    let mut disturbance = vec![None; n];
    let segments = cfg.segments.min(n);
    if segments > 0 && cfg.disturbed_fraction > 0.0 {
        let block = n / segments;
        let len =
            ((cfg.disturbed_fraction * n as f64 / segments as f64).round() as usize).min(block);
        for k in 0..segments {
            let start = k * block + rng.below(block - len + 1);
            let magnitude = rng.range(0.0, cfg.disturbance_max);
            let dir = rng.range(0.0, 2.0 * std::f64::consts::PI);
            let d = [magnitude * dir.cos(), magnitude * dir.sin()];
            for slot in &mut disturbance[start..start + len] {
                *slot = Some(d);
            }
        }
    }
    let truth = |i: usize| wrap_360(cfg.pattern.heading(i, n));
    let training = (0..n)
        .map(|i| {
            let true_deg = truth(i);
            let d = disturbance[i].unwrap_or([0.0, 0.0]);
            let extra = [
                cfg.noise_sd * rng.normal() + d[0],
                cfg.noise_sd * rng.normal() + d[1],
            ];
            let field = errors.measure(true_deg, extra);
            let mut reference_deg = truth(i.saturating_sub(cfg.reference_lag_samples));
            if cfg.reference_noise_deg > 0.0 {
                reference_deg = wrap_360(reference_deg + cfg.reference_noise_deg * rng.normal());
            }
            SimSample {
                true_deg,
                reference_deg,
                compass_deg: errors.compass_of(field),
                field,
                disturbed: disturbance[i].is_some(),
            }
        })
        .collect();
    Scenario { errors, training }
}

/// A disturbance-free test set of `n` random true headings with per-axis
/// noise `noise_sd` (0 for the noise-free set).
pub fn test_set(errors: &SensorErrors, n: usize, noise_sd: f64, rng: &mut Rng) -> Vec<SimSample> {
    (0..n)
        .map(|_| {
            let true_deg = rng.range(0.0, 360.0);
            let extra = [noise_sd * rng.normal(), noise_sd * rng.normal()];
            let field = errors.measure(true_deg, extra);
            SimSample {
                true_deg,
                reference_deg: true_deg,
                compass_deg: errors.compass_of(field),
                field,
                disturbed: false,
            }
        })
        .collect()
}

/// Heading errors of a calibration on the protocol's two test sets.
///
/// ```
/// use magcal::sim::{paper_draw, score, SimConfig};
/// let draw = paper_draw(&SimConfig::paper(0.0), 1);
/// // The uncalibrated compass, scored against the truth.
/// let raw = score(&draw.errors, 1000, 0.0, 9, |compass| compass);
/// assert!(raw.clean_rms_deg > 1.0); // what calibration is for
/// assert!(raw.floor_rms_deg < 1e-9); // no noise: a perfect calibration scores 0
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// RMS error on the noisy test set (the paper's set-up), degrees.
    pub noisy_rms_deg: f64,
    /// Mean error on the noisy test set, degrees.
    pub noisy_mean_deg: f64,
    /// RMS error on the noise-free test set (the model's own error), degrees.
    pub clean_rms_deg: f64,
    /// Mean error on the noise-free test set, degrees.
    pub clean_mean_deg: f64,
    /// What a perfect calibration scores on the noisy set: the noise floor.
    pub floor_rms_deg: f64,
}

/// Scores `correct` (compass heading to true heading, degrees) on two fresh
/// disturbance-free sets of `n` random headings of the sensor `errors`: one
/// with per-axis noise `noise_sd`, one noise-free. `seed` fixes both sets.
pub fn score(
    errors: &SensorErrors,
    n: usize,
    noise_sd: f64,
    seed: u64,
    correct: impl Fn(f64) -> f64,
) -> Score {
    let mut rng = Rng::new(seed);
    let noisy = test_set(errors, n, noise_sd, &mut rng);
    let clean = test_set(errors, n, 0.0, &mut rng);
    let stats = |errs: Vec<f64>| {
        let n = errs.len().max(1) as f64;
        let mean = errs.iter().sum::<f64>() / n;
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        (rms, mean)
    };
    let error_of = |s: &SimSample| crate::angle::wrap_180(correct(s.compass_deg) - s.true_deg);
    let (noisy_rms_deg, noisy_mean_deg) = stats(noisy.iter().map(error_of).collect());
    let (clean_rms_deg, clean_mean_deg) = stats(clean.iter().map(error_of).collect());
    let (floor_rms_deg, _) = stats(
        noisy
            .iter()
            .map(|s| {
                let perfect = errors
                    .true_heading_of(s.compass_deg)
                    .unwrap_or(s.compass_deg);
                crate::angle::wrap_180(perfect - s.true_deg)
            })
            .collect(),
    );
    Score {
        noisy_rms_deg,
        noisy_mean_deg,
        clean_rms_deg,
        clean_mean_deg,
        floor_rms_deg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angle::wrap_180;

    #[test]
    fn perfect_calibration_scores_the_floor() {
        let e = SensorErrors::draw(&SimConfig::paper(0.125), &mut Rng::new(4));
        let s = score(&e, 960, 0.035, 1, |c| e.true_heading_of(c).unwrap());
        assert!(s.clean_rms_deg < 1e-9);
        assert_eq!(s.noisy_rms_deg, s.floor_rms_deg);
        assert!((0.5..3.0).contains(&s.floor_rms_deg), "{s:?}");
        let raw = score(&e, 960, 0.035, 1, |c| c);
        assert!(raw.clean_rms_deg > 5.0, "{raw:?}");
    }

    #[test]
    fn inverse_undoes_the_distortion() {
        let cfg = SimConfig::paper(0.125);
        let mut rng = Rng::new(3);
        for _ in 0..20 {
            let e = SensorErrors::draw(&cfg, &mut rng);
            for k in 0..72 {
                let t = k as f64 * 5.0;
                let compass = e.compass_of(e.measure(t, [0.0, 0.0]));
                let back = e.true_heading_of(compass).unwrap();
                assert!(
                    wrap_180(back - t).abs() < 1e-9,
                    "{t} -> {compass} -> {back}"
                );
            }
        }
    }

    #[test]
    fn draw_has_the_protocol_shape() {
        for (fraction, per_segment) in [(0.0625, 5), (0.125, 10), (0.25, 20)] {
            let s = paper_draw(&SimConfig::paper(fraction), 11);
            assert_eq!(s.training.len(), 960);
            let disturbed = s.training.iter().filter(|x| x.disturbed).count();
            assert_eq!(disturbed, 12 * per_segment);
            // Twelve runs, one in each 80-sample block.
            for block in s.training.chunks(80) {
                let d: Vec<bool> = block.iter().map(|x| x.disturbed).collect();
                let runs = d.windows(2).filter(|w| !w[0] && w[1]).count() + d[0] as usize;
                assert_eq!(runs, 1);
            }
            let e = s.errors;
            assert!(e.bias_x.abs() <= 0.6 && e.bias_y.abs() <= 0.6);
            assert!((1.0..=2.0).contains(&e.sf_x) && (1.0..=2.0).contains(&e.sf_y));
            assert!(e.declination_deg.abs() <= 20.0);
        }
        let a = paper_draw(&SimConfig::paper(0.125), 5);
        let b = paper_draw(&SimConfig::paper(0.125), 5);
        assert_eq!(a.training, b.training);
    }
}
