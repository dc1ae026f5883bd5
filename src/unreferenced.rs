//! Training without a reference heading: the hard and soft iron from the
//! shape the readings trace ([`ShapeFit`]), for a calibration before GNSS
//! is available.
//!
//! The stages follow [`crate::pipeline`]'s, in field terms, and use the
//! same machinery:
//! 1. **Enough readings** for the shape the attitudes call for: an ellipse
//!    of the levelled field for a vehicle that stays near level, an
//!    ellipsoid of the body-frame field where roll or pitch varies by about
//!    10 degrees or more ([`Variant::for_tilt`]).
//! 2. **Consensus start** (robust only): the shape most minimal subsets
//!    agree with marks the disturbed readings ([`Consensus`]).
//! 3. **The shape's fit**, Tukey-reweighted with run scans until the
//!    weights settle ([`reweight::settle`]) on the readings' distance from
//!    the shape, relative to the field (which weighs like radians of
//!    heading); then, in 3-D, the dip fixes the rotation the shape leaves
//!    open ([`ShapeFit::refine_dip`]).
//! 4. **Gates**: at most half the readings rejected, and the kept readings'
//!    headings round the circle with no gap wider than `max_gap_deg`.
//! 5. **The offset**: the referenced samples in the window, if any, fix
//!    the one constant offset between magnetic and true heading
//!    (declination and mounting yaw); without them it is 0, and the model
//!    gives magnetic heading.
//! 6. **Report**: the error against the referenced samples where there are
//!    some (they took no part in the shape, so it is out of sample), else
//!    the heading error the field residual implies.

use crate::angle::{circular_mean_deg, wrap_180, wrap_pi};
use crate::config::{Config, ModelKind};
use crate::coverage;
use crate::error::Error;
use crate::field::{tilt_terms, ShapeFit, Variant, ELLIPSE_MIN, ELLIPSOID_MIN};
use crate::fitted::Trained;
use crate::models::field::Trained as FieldTrained;
use crate::report::TrainReport;
use crate::robust::consensus::Consensus;
use crate::robust::reweight::{self, Reweighted, SIGMA_FLOOR};
use crate::samples::{FieldReading, SampleWindow};
use crate::trained::TrainedModel;

/// Readings a shape needs at least, per coefficient: a fit on barely more
/// than its coefficients follows the noise.
const READINGS_PER_COEFFICIENT: usize = 4;
/// Candidates the consensus tries.
const TRIALS: usize = 300;
/// Most readings a candidate is scored on.
const SCORED: usize = 2000;
/// Fixed seed: the same readings give the same consensus.
const SEED: u64 = 0x5a_a9e;
/// Relative field error the consensus threshold assumes before any fit
/// has measured the noise (about 2 degrees of heading).
const CONSENSUS_SIGMA: f64 = 0.035;
/// Refits before each run scan.
const ROUNDS: usize = 40;

/// Most heading error, degrees, that a reference-free shape's residual may
/// amount to ([`crate::FieldCalibration::field_residual_deg`]): a shape
/// the readings go round leaves their noise (1 to 3 degrees for a car's
/// compass); one fitted to a highway's 16 degrees of heading, blurred by
/// switched loads, left 22 and erred by some 120.
const MAX_SHAPE_RESIDUAL_DEG: f64 = 10.0;

/// Least [`roundness`] of the kept levelled readings for a reference-free
/// ellipse: a vehicle's soft iron leaves the ellipse's axes within a ratio
/// of about 0.6 (the simulator's vehicles: 0.7 or more), while an even arc
/// of a circle has 0.3 at about 110 degrees and 0.07 at 16.
const MIN_ROUNDNESS: f64 = 0.3;

/// The readings' spread across their principal direction over their spread
/// along it (the square root of the eigenvalues' ratio of their
/// covariance), 0 to 1: the axes' ratio of an ellipse they go round, far
/// less for an arc of one. 0 for fewer than two readings.
fn roundness(points: impl Iterator<Item = [f64; 2]>) -> f64 {
    let (mut n, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for [x, y] in points {
        n += 1.0;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    if n < 2.0 {
        return 0.0;
    }
    let (mx, my) = (sx / n, sy / n);
    let (a, b, c) = (sxx / n - mx * mx, sxy / n - mx * my, syy / n - my * my);
    let (mean, half) = ((a + c) / 2.0, (((a - c) / 2.0).powi(2) + b * b).sqrt());
    let (large, small) = (mean + half, (mean - half).max(0.0));
    if large > 0.0 {
        (small / large).sqrt()
    } else {
        0.0
    }
}

/// Trains the hard- and soft-iron model of the field readings in `window`
/// without reference headings (those referenced fix only its offset).
pub(crate) fn train(window: &SampleWindow, config: &Config) -> Result<Trained, Error> {
    // The readings, and where they sit in the window.
    let index: Vec<usize> = window
        .iter()
        .enumerate()
        .filter(|(_, s)| s.field.is_some())
        .map(|(i, _)| i)
        .collect();
    let samples: Vec<_> = window.iter().collect();
    let readings: Vec<FieldReading> = index.iter().filter_map(|&i| samples[i].field).collect();
    let n = readings.len();
    // 1. Enough readings for the shape.
    let tilt: Vec<[f64; 2]> = readings
        .iter()
        .map(|r| tilt_terms(r.roll_deg, r.pitch_deg))
        .collect();
    let variant = Variant::for_tilt(&tilt);
    let three_d = variant == Variant::Body;
    let (shape, coefficients) = if three_d {
        ("an ellipsoid (the attitude varies in 3-D)", ELLIPSOID_MIN)
    } else {
        ("an ellipse of the levelled field", ELLIPSE_MIN)
    };
    let needed = READINGS_PER_COEFFICIENT * coefficients;
    if n < needed {
        return Err(Error::InsufficientData(format!(
            "{n} field readings, need at least {needed} to fit {shape} without reference \
             headings (or enough samples with a reference heading for the field model)"
        )));
    }
    let fit = |weights: &[f64]| {
        let rows = readings.iter().zip(weights.iter().copied());
        if three_d {
            ShapeFit::ellipsoid(rows)
        } else {
            ShapeFit::ellipse(rows)
        }
    };
    let singular = || {
        Error::InsufficientData(format!(
            "the field readings do not fix {shape}: turn the vehicle through a full circle"
        ))
    };
    // 2. Consensus start.
    let mut weights = if config.robust {
        consensus_weights(&readings, three_d, coefficients).unwrap_or_else(|| vec![1.0; n])
    } else {
        vec![1.0; n]
    };
    // 3. The shape, reweighted until settled.
    let mut settling = Settling {
        shape: fit(&weights).ok_or_else(singular)?,
        readings: &readings,
        fit: &fit,
        refits: 1,
    };
    let sigma = if config.robust {
        reweight::settle(&mut settling, &mut weights, ROUNDS)
    } else {
        let r: Vec<f64> = readings
            .iter()
            .map(|r| settling.shape.residual(r))
            .collect();
        crate::robust::mad_sigma(&r, SIGMA_FLOOR)
    };
    let (mut shape_fit, refits) = (settling.shape, settling.refits);
    let kept = || readings.iter().zip(weights.iter().copied());
    let vertical = match variant {
        Variant::Body => {
            let vertical = shape_fit.refine_dip(kept());
            shape_fit.refine_joint(kept(), vertical)
        }
        Variant::Levelled { tilt } => {
            shape_fit.refine_tilt(kept(), tilt);
            0.0
        }
    };
    let magnetic = shape_fit.field_model(0.0, vertical).ok_or_else(singular)?;
    let heading_deg: Vec<f64> = readings
        .iter()
        .map(|r| magnetic.heading_rad(r).to_degrees())
        .collect();
    // 4. Gates.
    let rejected = weights.iter().filter(|&&w| w == 0.0).count();
    if rejected * 2 > n {
        return Err(Error::InsufficientData(format!(
            "{rejected} of {n} field readings look disturbed; too few clean readings are left"
        )));
    }
    let kept_headings = || {
        heading_deg
            .iter()
            .zip(&weights)
            .filter(|(_, &w)| w > 0.0)
            .map(|(h, _)| *h)
    };
    // An arc does not fix the ellipse it is part of: a fit of a highway's
    // 16 degrees went round a wrong shape that spread its headings over
    // the circle, and erred by some 120 degrees. The readings' own spread
    // across their principal direction says so before any shape does.
    if !three_d {
        let roundness = roundness(
            readings
                .iter()
                .zip(&weights)
                .filter(|(_, &w)| w > 0.0)
                .map(|(r, _)| [r.levelled.x, r.levelled.y]),
        );
        if roundness < MIN_ROUNDNESS {
            return Err(Error::InsufficientData(format!(
                "the field readings trace only part of an ellipse (their spread across it is \
                 {roundness:.2} of their spread along it, less than {MIN_ROUNDNESS}): without \
                 reference headings the readings must go round the circle; turn the vehicle \
                 through a full circle, or add the samples with their reference heading"
            )));
        }
    }
    let gap = coverage::largest_gap_deg(kept_headings());
    if gap > config.max_gap_deg {
        return Err(Error::InsufficientData(format!(
            "the field readings leave a gap of {gap:.1} deg of heading, more than \
             max_gap_deg {:.1}: without reference headings the readings must go round the \
             circle; turn the vehicle through a full circle",
            config.max_gap_deg
        )));
    }
    // 5. The offset, from the referenced samples the shape kept.
    let referenced: Vec<(usize, f64)> = index
        .iter()
        .enumerate()
        .filter(|(k, _)| weights[*k] > 0.0)
        .filter_map(|(k, &i)| samples[i].reference_deg.map(|r| (k, r)))
        .collect();
    let offset_deg = circular_mean_deg(
        referenced
            .iter()
            .map(|&(k, r)| wrap_180(r - heading_deg[k])),
    )
    .map(wrap_180)
    .unwrap_or(0.0);
    let field = shape_fit
        .field_model(offset_deg.to_radians(), vertical)
        .ok_or_else(singular)?;
    let model = TrainedModel::new(FieldTrained::alone(field));
    // 6. Report.
    let mut calibration = field.calibration(
        readings
            .iter()
            .zip(&weights)
            .map(|(r, &w)| (*r, field.heading_rad(r), w)),
    );
    calibration.reference_free = true;
    let noise_deg = sigma.to_degrees();
    let rms = |errors: &mut dyn Iterator<Item = f64>| {
        let (sum, count) = errors.fold((0.0, 0usize), |(s, k), e| (s + e * e, k + 1));
        (count > 0).then(|| (sum / count as f64).sqrt())
    };
    let against_reference = rms(&mut referenced
        .iter()
        .map(|&(k, r)| wrap_pi((r - offset_deg - heading_deg[k]).to_radians()).to_degrees()));
    let uncalibrated = rms(&mut referenced
        .iter()
        .map(|&(k, r)| wrap_180(r - samples[index[k]].compass_deg)));
    let implied = calibration.field_residual_deg;
    if config.robust && implied > MAX_SHAPE_RESIDUAL_DEG {
        return Err(Error::InsufficientData(format!(
            "the field readings do not lie on one {}: the kept readings' distance from the \
             fitted one amounts to {implied:.1} deg of heading, more than \
             {MAX_SHAPE_RESIDUAL_DEG:.0} (too little of the circle to fix the shape, or \
             disturbances throughout): turn the vehicle through a full circle, or add the \
             samples with their reference heading",
            if three_d { "ellipsoid" } else { "ellipse" }
        )));
    }
    let mut rejected_flags = vec![false; window.len()];
    for (k, &i) in index.iter().enumerate() {
        rejected_flags[i] = weights[k] == 0.0;
    }
    let report = TrainReport {
        samples_used: n as u32,
        samples_rejected: rejected as u32,
        iterations: refits.min(u32::MAX as usize) as u32,
        train_rms_deg: against_reference.unwrap_or(implied),
        max_gap_deg: gap,
        noise_deg,
        offset_deg,
        cv_rms_deg: against_reference.unwrap_or(implied),
        uncalibrated_rms_deg: uncalibrated.unwrap_or(0.0),
        samples_dropped: window.dropped().min(u32::MAX as u64) as u32,
        model: ModelKind::HardSoftIron,
        field: Some(calibration),
        signature_change: None,
        aux: Vec::new(),
    };
    Ok(Trained {
        model,
        report,
        rejected: rejected_flags,
    })
}

/// Start weights: the consensus shape of minimal subsets, refined by
/// Tukey reweighting; `None` with too few readings.
fn consensus_weights(
    readings: &[FieldReading],
    three_d: bool,
    coefficients: usize,
) -> Option<Vec<f64>> {
    let n = readings.len();
    let fit = |rows: &mut dyn Iterator<Item = (&FieldReading, f64)>| {
        let rows: Vec<(&FieldReading, f64)> = rows.collect();
        if three_d {
            ShapeFit::ellipsoid(rows.into_iter())
        } else {
            ShapeFit::ellipse(rows.into_iter())
        }
    };
    Consensus {
        subset_size: coefficients,
        trials: TRIALS,
        seed: SEED,
        tau2: (3.0 * CONSENSUS_SIGMA).powi(2),
    }
    .start_weights(
        n,
        n.div_ceil(SCORED),
        |subset| fit(&mut subset.iter().map(|&i| (&readings[i], 1.0))),
        |every, weights| fit(&mut readings.iter().step_by(every).zip(weights.iter().copied())),
        |shape, stride| {
            readings
                .iter()
                .step_by(stride)
                .map(|r| shape.residual(r))
                .collect()
        },
        SIGMA_FLOOR,
    )
}

/// A shape being reweighted: what [`reweight::settle`] drives.
struct Settling<'a, F: Fn(&[f64]) -> Option<ShapeFit>> {
    shape: ShapeFit,
    readings: &'a [FieldReading],
    fit: &'a F,
    refits: usize,
}

impl<F: Fn(&[f64]) -> Option<ShapeFit>> Reweighted for Settling<'_, F> {
    fn residuals(&self, out: &mut [f64]) {
        for (o, r) in out.iter_mut().zip(self.readings) {
            *o = self.shape.residual(r);
        }
    }

    fn residuals_at(&self, at: &[usize], out: &mut [f64]) {
        for (o, &i) in out.iter_mut().zip(at) {
            *o = self.shape.residual(&self.readings[i]);
        }
    }

    /// A singular refit (the weights left too few readings) keeps the
    /// previous shape; the gates then refuse the training.
    fn refit(&mut self, weights: &[f64], _sigma: f64, _round: usize) {
        self.refits += 1;
        if let Some(shape) = (self.fit)(weights) {
            self.shape = shape;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roundness_is_the_axes_ratio_of_an_ellipse_and_small_for_an_arc() {
        let arc = |w: f64, a: f64, b: f64| {
            (0..720).map(move |k| {
                let t = (k as f64 / 720.0 * w).to_radians();
                [5.0 + a * t.cos(), -3.0 + b * t.sin()]
            })
        };
        assert!((roundness(arc(360.0, 2.0, 1.4)) - 0.7).abs() < 1e-3);
        assert!((roundness(arc(360.0, 1.0, 1.0)) - 1.0).abs() < 1e-3);
        let sixteen = roundness(arc(16.0, 1.0, 1.0));
        assert!(sixteen < 0.1, "{sixteen}");
        let wide = roundness(arc(150.0, 1.0, 1.0));
        assert!(wide > MIN_ROUNDNESS, "{wide}");
        assert_eq!(roundness([[1.0, 2.0]].into_iter()), 0.0);
    }
}
