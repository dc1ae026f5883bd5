//! The sensor's field as a function of the true heading and attitude, with
//! hard and soft iron: what the field models fit against the reference
//! heading and invert to correct a reading.
//!
//! Two forms, chosen from what the samples can observe:
//! - [`LevelledFieldModel`]: the levelled field `m_h = P u(psi) + q + K t`
//!   (eq. 1, `u(psi) = (cos psi, sin psi)`, `t = (sin pitch, sin roll)`),
//!   six coefficients for a vehicle that stays level, ten where its tilt
//!   varies by a few degrees (a car): exact to first order in the tilt;
//! - [`BodyFieldModel`]: the body-frame field `W (m - b) = R^T n` in 3-D,
//!   where the attitude varies widely (a boat rolling, a drone, a
//!   hand-held device), when the vertical hard iron is observable.
//!
//! Both are linear in their unknowns once the reference heading is known,
//! far better conditioned than an ellipse or ellipsoid fit of the readings
//! alone, and hold whatever the hard iron's size: where it is stronger than
//! the Earth's field the compass heading sweeps only part of the circle,
//! but the field still determines the heading. A minimal-subset consensus
//! ([`Consensus`]) finds the clean majority before any least squares, as
//! [`crate::iron`] does for headings.

mod attitude;
pub(crate) mod aux;
mod aux_shape;
mod body;
mod calibration;
mod change;
mod levelled;
#[cfg(target_arch = "x86_64")]
mod scoring;
mod shape;
mod spread;

use serde::{Deserialize, Serialize};

pub(crate) use attitude::AttitudeSpread;
pub(crate) use aux_shape::unreferenced as aux_unreferenced;
pub(crate) use body::BodyFieldModel;
pub use calibration::{FieldCalibration, FieldVariant};
pub(crate) use change::change_point;
pub(crate) use levelled::{tilt_terms, LevelledFieldModel};
pub(crate) use shape::{ShapeFit, ELLIPSE_MIN, ELLIPSOID_MIN};
pub(crate) use spread::Spread;

use crate::angle::wrap_pi;
use crate::heading::{LevelledField, Tilt};
use crate::robust::consensus::Consensus;
use crate::samples::FieldReading;

/// Candidates a consensus tries.
const TRIALS: usize = 300;
/// Most samples a candidate is scored on.
const SCORED: usize = 2000;
/// Fixed seed: the same data give the same consensus.
const SEED: u64 = 0xf1e1_d5ee;
/// Noise scale (radians, about 2 degrees) the consensus threshold assumes
/// before any fit has measured it: a vehicle compass's.
const CONSENSUS_SIGMA: f64 = 0.035;

/// Which form of the field model a window of samples calls for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Variant {
    /// The levelled field, with the tilt terms the samples can observe.
    Levelled {
        /// Whether the pitch and the roll terms are fitted.
        tilt: [bool; 2],
    },
    /// The body-frame field in 3-D.
    Body,
}

/// Spread of a tilt angle (standard deviation of its sine, about half a
/// degree) from which the levelled model fits its tilt term: below it the
/// term is not observable, and a vehicle that level needs none.
const TILT_OBSERVABLE: f64 = 0.0087;
/// Spread of roll or pitch (standard deviation of the sine, about 10
/// degrees) from which the 3-D model is fitted: beyond the first-order tilt
/// terms' reach, and enough to observe the vertical hard iron.
const ATTITUDE_OBSERVABLE: f64 = 0.17;

impl Variant {
    /// The variant for samples whose tilt terms are `tilt`
    /// ([`tilt_terms`]).
    pub(crate) fn for_tilt(tilt: &[[f64; 2]]) -> Variant {
        let n = tilt.len().max(1) as f64;
        let mut spread = [0.0; 2];
        for (j, s) in spread.iter_mut().enumerate() {
            let mean = tilt.iter().map(|t| t[j]).sum::<f64>() / n;
            *s = (tilt.iter().map(|t| (t[j] - mean).powi(2)).sum::<f64>() / n).sqrt();
        }
        if spread.iter().any(|&s| s >= ATTITUDE_OBSERVABLE) {
            Variant::Body
        } else {
            Variant::Levelled {
                tilt: spread.map(|s| s >= TILT_OBSERVABLE),
            }
        }
    }
}

/// A fitted field model of either form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "variant", rename_all = "snake_case")]
pub(crate) enum SensorField {
    /// The levelled field model.
    Levelled(LevelledFieldModel),
    /// The body-frame field model.
    Body(BodyFieldModel),
}

/// One sample of a field fit: the reading, its true heading (radians), its
/// least-squares weight.
pub(crate) type Sample = (FieldReading, f64, f64);

impl SensorField {
    /// Weighted least squares of `variant` on `samples`; `None` when they
    /// do not fix it.
    pub(crate) fn fit(
        variant: Variant,
        samples: impl Iterator<Item = Sample> + Clone,
    ) -> Option<SensorField> {
        match variant {
            Variant::Levelled { tilt } => LevelledFieldModel::fit(
                samples.map(|(r, psi, w)| {
                    (
                        [r.levelled.x, r.levelled.y],
                        (psi.cos(), psi.sin()),
                        tilt_terms(r.roll_deg, r.pitch_deg),
                        w,
                    )
                }),
                tilt,
            )
            .map(SensorField::Levelled),
            Variant::Body => BodyFieldModel::fit(samples).map(SensorField::Body),
        }
    }

    /// The true heading (radians) of a reading.
    #[inline]
    pub(crate) fn heading_rad(&self, r: &FieldReading) -> f64 {
        self.heading_of(r.mag, r.levelled, &Tilt::new(r.roll_deg, r.pitch_deg))
    }

    /// The true heading (radians) of the body-frame reading `mag`, whose
    /// levelled field is `levelled` at `tilt`.
    #[inline]
    pub(crate) fn heading_of(&self, mag: [f64; 3], levelled: LevelledField, tilt: &Tilt) -> f64 {
        match self {
            SensorField::Levelled(m) => {
                m.heading_rad([levelled.x, levelled.y], [tilt.sin_pitch, tilt.sin_roll])
            }
            SensorField::Body(m) => m.heading_rad(mag, tilt),
        }
    }

    /// How far a reading's field lies from the fitted Earth field, relative
    /// to its strength (non-negative): the magnitude's relative error, and in 3-D also the
    /// dip's (the levelled vertical component's), combined in quadrature.
    /// A disturbance or a changed hard iron moves the reading off the
    /// field; a relative error `e` can move the heading by about `e`
    /// radians.
    #[inline]
    pub(crate) fn misfit(&self, mag: [f64; 3], levelled: LevelledField, tilt: &Tilt) -> f64 {
        match self {
            SensorField::Levelled(m) => {
                m.misfit([levelled.x, levelled.y], [tilt.sin_pitch, tilt.sin_roll])
            }
            SensorField::Body(m) => m.misfit(mag, tilt),
        }
    }

    /// Whether the model's heading depends on the tilt beyond eq. (1): tilt
    /// terms, or the 3-D form.
    pub(crate) fn needs_tilt(&self) -> bool {
        match self {
            SensorField::Levelled(m) => m.k.iter().any(|&k| k != 0.0),
            SensorField::Body(_) => true,
        }
    }

    /// Checks a loaded model.
    pub(crate) fn validate(&self) -> Result<(), String> {
        match self {
            SensorField::Levelled(m) => m.validate(),
            SensorField::Body(m) => m.validate(),
        }
    }

    /// What the report says of the model, its residual over the samples
    /// `weights` keeps.
    pub(crate) fn calibration(
        &self,
        samples: impl Iterator<Item = Sample> + Clone,
    ) -> FieldCalibration {
        let mut cal = match self {
            SensorField::Levelled(m) => m.calibration(samples.clone()),
            SensorField::Body(m) => FieldCalibration {
                variant: FieldVariant::Body,
                soft_iron: m.soft_iron(),
                hard_iron: m.hard_iron(),
                tilt_terms: [0.0; 4],
                field_strength: m.strength(),
                field_residual: m.residual(samples.clone()),
                ..Default::default()
            },
        };
        cal.field_residual_deg = cal
            .field_residual
            .atan2(cal.field_strength)
            .to_degrees()
            .clamp(0.0, 180.0);
        let (mut sum, mut count) = (0.0, 0usize);
        for (r, _, w) in samples.clone() {
            if w > 0.0 {
                let tilt = Tilt::new(r.roll_deg, r.pitch_deg);
                sum += self.misfit(r.mag, r.levelled, &tilt).powi(2);
                count += 1;
            }
        }
        cal.misfit_rms = (sum / count.max(1) as f64).sqrt();
        let kept = samples.filter(|(_, _, w)| *w > 0.0);
        cal.coverage = match self {
            SensorField::Levelled(_) => {
                crate::coverage::circle_fraction(kept.map(|(_, psi, _)| psi.to_degrees()))
            }
            SensorField::Body(m) => {
                crate::coverage::sphere_fraction(kept.map(|(r, _, _)| m.calibrated(r.mag)))
            }
        };
        cal
    }
}

/// Start weights for a robust field fit of `variant`: the consensus model
/// of the readings at true headings `psi` (radians), refined by Tukey
/// reweighting (0 = disturbed). The levelled consensus leaves the tilt
/// terms out: they move headings by a few degrees at most, well inside its
/// threshold. `None` with fewer than ten samples or no usable subset.
pub(crate) fn consensus_weights(
    variant: Variant,
    readings: &[FieldReading],
    psi: &[f64],
    floor: f64,
) -> Option<Vec<f64>> {
    let n = readings.len();
    let consensus_variant = match variant {
        Variant::Levelled { .. } => Variant::Levelled { tilt: [false; 2] },
        Variant::Body => Variant::Body,
    };
    let consensus = Consensus {
        subset_size: match consensus_variant {
            Variant::Levelled { .. } => 3,
            Variant::Body => 5,
        },
        trials: TRIALS,
        seed: SEED,
        tau2: (3.0 * CONSENSUS_SIGMA).powi(2),
    };
    // The tilt of each reading once, not once per candidate scored; for the
    // levelled form its fields and tilt terms side by side.
    let tilts: Vec<Tilt> = readings
        .iter()
        .map(|r| Tilt::new(r.roll_deg, r.pitch_deg))
        .collect();
    let levelled: Vec<[f64; 2]> = readings
        .iter()
        .map(|r| [r.levelled.x, r.levelled.y])
        .collect();
    let tilt_terms: Vec<[f64; 2]> = tilts.iter().map(|t| [t.sin_pitch, t.sin_roll]).collect();
    consensus.start_weights(
        n,
        n.div_ceil(SCORED),
        |subset| {
            SensorField::fit(
                consensus_variant,
                subset.iter().map(|&i| (readings[i], psi[i], 1.0)),
            )
        },
        |every, weights| {
            let rows = (0..n).step_by(every).zip(weights);
            SensorField::fit(
                consensus_variant,
                rows.map(|(i, &w)| (readings[i], psi[i], w)),
            )
        },
        |model, stride| {
            #[cfg(target_arch = "x86_64")]
            if let (SensorField::Levelled(m), 1) = (&*model, stride) {
                if std::arch::is_x86_feature_detected!("avx2") {
                    let mut out = vec![0.0; n];
                    // SAFETY: the CPU has AVX2 (checked just above).
                    unsafe { scoring::residuals_avx2(m, &levelled, &tilt_terms, psi, &mut out) };
                    return out;
                }
            }
            (0..n)
                .step_by(stride)
                .map(|i| {
                    let r = &readings[i];
                    wrap_pi(psi[i] - model.heading_of(r.mag, r.levelled, &tilts[i]))
                })
                .collect()
        },
        floor,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::heading::level;
    use crate::sim::{vehicle_draw, VehicleConfig};

    fn readings(cfg: &VehicleConfig, seed: u64) -> (Vec<FieldReading>, Vec<f64>, Vec<bool>) {
        let s = vehicle_draw(cfg, seed);
        let r = s
            .training
            .iter()
            .map(|x| FieldReading {
                mag: x.mag,
                roll_deg: x.roll_deg,
                pitch_deg: x.pitch_deg,
                levelled: level(x.mag, x.roll_deg, x.pitch_deg).unwrap(),
                aux: [0.0; 4],
            })
            .collect();
        let psi = s
            .training
            .iter()
            .map(|x| x.reference_deg.to_radians())
            .collect();
        (r, psi, s.training.iter().map(|x| x.disturbed).collect())
    }

    #[test]
    fn the_variant_follows_the_attitude() {
        let tilt = |deg: f64| {
            let cfg = VehicleConfig::car(deg, 0.0);
            let (r, _, _) = readings(&cfg, 1);
            let t: Vec<[f64; 2]> = r
                .iter()
                .map(|r| tilt_terms(r.roll_deg, r.pitch_deg))
                .collect();
            Variant::for_tilt(&t)
        };
        assert_eq!(tilt(0.0), Variant::Levelled { tilt: [false; 2] });
        assert_eq!(tilt(3.0), Variant::Levelled { tilt: [true; 2] });
        assert_eq!(tilt(30.0), Variant::Body);
    }

    #[test]
    fn the_3d_model_recovers_a_rolling_vehicle_exactly() {
        let cfg = VehicleConfig {
            noise_sd: 0.0,
            reference_noise_deg: 0.0,
            ..VehicleConfig::car(30.0, 0.0)
        };
        let (r, psi, _) = readings(&cfg, 2);
        let model = SensorField::fit(
            Variant::Body,
            r.iter().zip(&psi).map(|(r, p)| (*r, *p, 1.0)),
        )
        .unwrap();
        for (r, p) in r.iter().zip(&psi) {
            assert!(wrap_pi(model.heading_rad(r) - p).abs() < 1e-7);
        }
        let cal = model.calibration(r.iter().zip(&psi).map(|(r, p)| (*r, *p, 1.0)));
        assert!(cal.field_residual < 1e-6, "{cal:?}");
        // The hard iron is the car's: 3 horizontal, 1 vertical field units
        // before soft iron.
        let b = cal.hard_iron;
        assert!(
            (b[0].hypot(b[1]) - 3.0).abs() < 0.6 && (b[2] - 1.0).abs() < 0.6,
            "{b:?}"
        );
    }

    /// The vector scoring gives the scalar residuals' bits.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_vector_scoring_gives_the_bits_of_the_scalar_one() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = crate::rng::Rng::new(11);
        for det_sign in [1.0, -1.0] {
            let model = LevelledFieldModel {
                p: [1.1 * det_sign, 0.2, -0.1, 0.9],
                q: [2.5, -1.6],
                k: [0.3, -0.2, 0.1, 0.4],
            };
            let n = 4001;
            let mut m: Vec<[f64; 2]> = (0..n)
                .map(|_| [rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)])
                .collect();
            let t: Vec<[f64; 2]> = (0..n)
                .map(|_| [rng.range(-0.1, 0.1), rng.range(-0.1, 0.1)])
                .collect();
            let mut psi: Vec<f64> = (0..n).map(|_| rng.range(-7.0, 7.0)).collect();
            // The hard iron itself (a zero direction), axes, NaN, far out.
            m[5] = model.q;
            m[9] = [model.q[0] + 1.0, model.q[1]];
            m[13] = [f64::NAN, 1.0];
            psi[17] = 100.0;
            psi[18] = -0.0;
            let mut out = vec![0.0; n];
            // SAFETY: the CPU has AVX2 (checked above).
            unsafe { scoring::residuals_avx2(&model, &m, &t, &psi, &mut out) };
            for i in 0..n {
                let want = wrap_pi(psi[i] - model.heading_rad(m[i], t[i]));
                assert_eq!(
                    out[i].to_bits(),
                    want.to_bits(),
                    "{i}: {} vs {want}",
                    out[i]
                );
            }
        }
    }

    #[test]
    fn consensus_rejects_disturbed_stretches_in_both_forms() {
        for tilt in [0.0, 30.0] {
            let cfg = VehicleConfig {
                disturbance_max: 0.6,
                ..VehicleConfig::car(tilt, 0.125)
            };
            let (r, psi, disturbed) = readings(&cfg, 3);
            let t: Vec<[f64; 2]> = r
                .iter()
                .map(|r| tilt_terms(r.roll_deg, r.pitch_deg))
                .collect();
            let w = consensus_weights(Variant::for_tilt(&t), &r, &psi, 1e-3).unwrap();
            let clean_kept = (0..r.len())
                .filter(|&i| !disturbed[i] && w[i] > 0.0)
                .count();
            let clean = disturbed.iter().filter(|&&d| !d).count();
            assert!(
                clean_kept * 100 >= clean * 95,
                "tilt {tilt}: {clean_kept} of {clean}"
            );
            let rejected = (0..r.len())
                .filter(|&i| disturbed[i] && w[i] == 0.0)
                .count();
            assert!(rejected > 0, "tilt {tilt}");
        }
    }
}
