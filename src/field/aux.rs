//! Fields that follow a current, not the heading: a drone's motors, an
//! electric car's traction current, a boat's autopilot drive, a car's fans
//! and heaters. Each adds a body-frame field at the magnetometer that is
//! linear in a quantity the vehicle knows (the current, the throttle, a
//! relay's state): `m = m_0 + sum_k c_k a_k`, where `m_0` is the reading
//! without it and `c_k` the 3-D offset per unit of auxiliary input `a_k`
//! (ArduPilot's `COMPASS_MOT`, PX4's `CAL_MAG_COMP_TYP`).
//!
//! The offsets are fitted jointly with hard and soft iron, in the form the
//! samples call for ([`Variant`]):
//! - levelled: `level(m) = P u(psi) + q + K t + L(t) C a`, where `L(t)` is
//!   the levelling of eq. (1) at the reading's own tilt: linear in `P`,
//!   `q`, `K` and `C`; the vertical component of each `c_k` only where the
//!   tilt varies (it reaches the levelled field through the tilt alone);
//! - 3-D: `W m - c - R^T n - E a = 0`, homogeneous and linear as the
//!   [`BodyFieldModel`](super::BodyFieldModel) is, with `C = W^-1 E`;
//!
//! robustly (Tukey reweighting on the fit's own field residuals). The
//! readings, compensated (`m - C a`), then go through the field model's
//! training as any others: an input that is not fitted changes nothing
//! there.
//!
//! The stationary procedure (ArduPilot's): held still at one heading with
//! the motors run up and down, the readings are `m_0 + C a` with `m_0`
//! constant, and a regression of the readings on the inputs gives `C` with
//! no reference and whatever the heading ([`stationary`]).
//!
//! An input that never varies in the window is not fitted (its field is
//! part of the hard iron there); one that varies together with the heading
//! cannot be told from the soft iron and is not fitted either
//! ([`AuxState`]).

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

use super::body::earth_to_body;
use super::Variant;
use crate::heading::{level, Tilt};
use crate::report::AuxState;
use crate::robust::{mad_sigma, tukey_weight, TUKEY_C};
use crate::samples::FieldReading;

/// Most auxiliary inputs a reading carries.
pub(crate) const MAX_INPUTS: usize = 4;

/// Relative spread (standard deviation over the mean magnitude) below which
/// an input is taken as constant.
const CONSTANT: f64 = 1e-9;
/// An input whose variance the heading explains to within this fraction
/// (the fit's other regressors leave less of it than this) is not
/// separable from the soft and hard iron.
const SEPARABLE: f64 = 0.05;
/// Readings whose attitude varies by less than this (standard deviation,
/// degrees) and whose field the inputs explain to within [`STILL`] of its
/// magnitude are taken as stationary.
const STILL_ATTITUDE_DEG: f64 = 0.5;
/// See [`STILL_ATTITUDE_DEG`]: 2 % of the field, about a degree of heading
/// at a horizontal field of half the total.
const STILL: f64 = 0.02;
/// Fewest readings a stationary fit takes.
const STILL_MIN: usize = 20;
/// Tukey reweighting rounds of the joint fit.
const ROUNDS: usize = 8;

/// The 3-D offset per unit of each auxiliary input, in the sensor's axes
/// and unit: what a correction subtracts from a reading before anything
/// else.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct AuxOffsets {
    /// `c_k`, one per input.
    pub(crate) per_unit: Vec<[f64; 3]>,
}

impl AuxOffsets {
    /// Zero offsets for `n` inputs.
    pub(crate) fn zeros(n: usize) -> Self {
        AuxOffsets {
            per_unit: vec![[0.0; 3]; n],
        }
    }

    /// Inputs the offsets take.
    pub(crate) fn count(&self) -> usize {
        self.per_unit.len()
    }

    /// The reading without the inputs' field: `m - sum_k c_k a_k`.
    #[inline]
    pub(crate) fn compensate(&self, mag: [f64; 3], aux: &[f64]) -> [f64; 3] {
        let mut m = mag;
        for (c, &a) in self.per_unit.iter().zip(aux) {
            for j in 0..3 {
                m[j] -= c[j] * a;
            }
        }
        m
    }

    /// Checks a loaded set.
    pub(crate) fn validate(&self) -> Result<(), String> {
        if self.per_unit.len() > MAX_INPUTS {
            return Err(format!(
                "the model has {} auxiliary inputs, at most {MAX_INPUTS} are possible",
                self.per_unit.len()
            ));
        }
        if !self.per_unit.iter().flatten().all(|x| x.is_finite()) {
            return Err("an auxiliary input's offset is not finite".into());
        }
        Ok(())
    }
}

/// `reading` with its field compensated by `offsets` (levelled again with
/// its own tilt, as an add levels it).
pub(crate) fn compensated(reading: &FieldReading, offsets: &AuxOffsets) -> Option<FieldReading> {
    let mag = offsets.compensate(reading.mag, &reading.aux[..offsets.count()]);
    let levelled = level(mag, reading.roll_deg, reading.pitch_deg).ok()?;
    Some(FieldReading {
        mag,
        levelled,
        ..*reading
    })
}

/// What the fit of the auxiliary inputs found: the offsets to compensate
/// with, and per input what became of it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct AuxFit {
    /// The offsets the training compensates with.
    pub(crate) offsets: AuxOffsets,
    /// Per input: fitted, kept from before, or why not fitted.
    pub(crate) states: Vec<AuxState>,
    /// Per input: its standard deviation over the readings.
    pub(crate) spread: Vec<f64>,
}

/// The mean and standard deviation of each of the `n` inputs.
fn moments(readings: &[FieldReading], n: usize) -> (Vec<f64>, Vec<f64>) {
    let count = readings.len().max(1) as f64;
    let mean: Vec<f64> = (0..n)
        .map(|k| readings.iter().map(|r| r.aux[k]).sum::<f64>() / count)
        .collect();
    let sd = (0..n)
        .map(|k| {
            (readings
                .iter()
                .map(|r| (r.aux[k] - mean[k]).powi(2))
                .sum::<f64>()
                / count)
                .sqrt()
        })
        .collect();
    (mean, sd)
}

/// Whether an input of this mean and spread varies.
fn varies(mean: f64, sd: f64, readings: &[FieldReading], k: usize) -> bool {
    let scale = readings
        .iter()
        .map(|r| r.aux[k].abs())
        .fold(mean.abs(), f64::max);
    sd > CONSTANT * scale && sd > 0.0
}

/// The starting point of a fit: the inputs that vary, and for those that
/// do not the offsets kept from before (`prior`) or zero.
pub(super) fn start(
    readings: &[FieldReading],
    n: usize,
    prior: Option<&AuxOffsets>,
) -> (AuxFit, Vec<usize>) {
    let (mean, sd) = moments(readings, n);
    let prior = prior.filter(|p| p.count() == n);
    let mut fit = AuxFit {
        offsets: prior.cloned().unwrap_or_else(|| AuxOffsets::zeros(n)),
        states: vec![AuxState::Constant; n],
        spread: sd.clone(),
    };
    let mut varying = Vec::new();
    for k in 0..n {
        if varies(mean[k], sd[k], readings, k) {
            varying.push(k);
        } else if prior.is_some() {
            fit.states[k] = AuxState::Kept;
        }
    }
    (fit, varying)
}

/// The stationary procedure: readings at one attitude and heading whose
/// field follows the inputs that vary, `m = m_0 + C a`. `Some` with the
/// offsets (those of inputs that do not vary kept from `prior`, or zero)
/// when the readings are stationary and some input varies.
pub(crate) fn stationary(
    readings: &[FieldReading],
    n: usize,
    prior: Option<&AuxOffsets>,
) -> Option<AuxFit> {
    if n == 0 || readings.len() < STILL_MIN {
        return None;
    }
    let sd_deg = |f: fn(&FieldReading) -> f64| {
        let count = readings.len() as f64;
        let mean = readings.iter().map(f).sum::<f64>() / count;
        (readings.iter().map(|r| (f(r) - mean).powi(2)).sum::<f64>() / count).sqrt()
    };
    if sd_deg(|r| r.roll_deg) > STILL_ATTITUDE_DEG || sd_deg(|r| r.pitch_deg) > STILL_ATTITUDE_DEG {
        return None;
    }
    let (mut fit, varying) = start(readings, n, prior);
    if varying.is_empty() {
        return None;
    }
    // m = m_0 + sum_k c_k (a_k - a_k0), the inputs not fitted compensated.
    let np = 1 + varying.len();
    let mut ata = DMatrix::<f64>::zeros(np, np);
    let mut atm = DMatrix::<f64>::zeros(np, 3);
    let mut row = DVector::<f64>::zeros(np);
    let fixed = |r: &FieldReading| {
        let mut m = r.mag;
        for k in (0..n).filter(|k| !varying.contains(k)) {
            for j in 0..3 {
                m[j] -= fit.offsets.per_unit[k][j] * r.aux[k];
            }
        }
        m
    };
    for r in readings {
        row[0] = 1.0;
        for (i, &k) in varying.iter().enumerate() {
            row[1 + i] = r.aux[k];
        }
        ata.syger(1.0, &row, &row, 1.0);
        let m = fixed(r);
        for j in 0..3 {
            for i in 0..np {
                atm[(i, j)] += row[i] * m[j];
            }
        }
    }
    let x = ata.cholesky()?.solve(&atm);
    let (mut sum, mut field) = (0.0, 0.0);
    for r in readings {
        let m = fixed(r);
        let mut e = [0.0; 3];
        for j in 0..3 {
            e[j] = m[j] - x[(0, j)];
            for (i, &k) in varying.iter().enumerate() {
                e[j] -= x[(1 + i, j)] * r.aux[k];
            }
        }
        sum += e.iter().map(|v| v * v).sum::<f64>();
    }
    for j in 0..3 {
        field += x[(0, j)].powi(2);
    }
    let residual = (sum / readings.len() as f64).sqrt();
    if residual.is_nan() || residual > STILL * field.sqrt() {
        return None;
    }
    for (i, &k) in varying.iter().enumerate() {
        fit.offsets.per_unit[k] = [x[(1 + i, 0)], x[(1 + i, 1)], x[(1 + i, 2)]];
        fit.states[k] = AuxState::Fitted;
    }
    Some(fit)
}

/// The joint fit of the inputs' offsets with hard and soft iron in
/// `variant`, on readings at true headings `psi` (radians). Inputs that do
/// not vary, or vary with the heading, are not fitted (kept from `prior`,
/// or zero).
pub(crate) fn fit(
    readings: &[FieldReading],
    psi: &[f64],
    n: usize,
    variant: Variant,
    prior: Option<&AuxOffsets>,
) -> AuxFit {
    let (mut fit, varying) = start(readings, n, prior);
    let had_prior = prior.is_some_and(|p| p.count() == n);
    // Separable: the heading's regressors leave enough of the input's
    // variance over.
    let mut fitted = Vec::new();
    for &k in &varying {
        if separable(readings, psi, k) {
            fitted.push(k);
        } else {
            fit.states[k] = AuxState::NotSeparable;
            if !had_prior {
                fit.offsets.per_unit[k] = [0.0; 3];
            }
        }
    }
    if fitted.is_empty() {
        return fit;
    }
    let fixed: Vec<usize> = (0..n).filter(|k| !fitted.contains(k)).collect();
    let base: Vec<[f64; 3]> = readings
        .iter()
        .map(|r| {
            let mut m = r.mag;
            for &k in &fixed {
                for j in 0..3 {
                    m[j] -= fit.offsets.per_unit[k][j] * r.aux[k];
                }
            }
            m
        })
        .collect();
    let mut weights = vec![1.0; readings.len()];
    let mut solution = None;
    for _ in 0..ROUNDS {
        let solved = match variant {
            Variant::Levelled { tilt } => levelled(readings, &base, psi, &weights, tilt, &fitted),
            Variant::Body => body(readings, &base, psi, &weights, &fitted),
        };
        let Some((c, residuals)) = solved else { break };
        solution = Some(c);
        let sigma = mad_sigma(&residuals, 1e-12);
        let next: Vec<f64> = residuals
            .iter()
            .map(|&r| tukey_weight(r, TUKEY_C * sigma))
            .collect();
        if next == weights {
            break;
        }
        weights = next;
    }
    if let Some(c) = solution {
        for (i, &k) in fitted.iter().enumerate() {
            fit.offsets.per_unit[k] = c[i];
            fit.states[k] = AuxState::Fitted;
        }
    }
    fit
}

/// Whether input `k` varies independently enough of the heading: the
/// fraction of its variance that a regression on `(1, cos psi, sin psi)`
/// leaves is at least [`SEPARABLE`].
pub(super) fn separable(readings: &[FieldReading], psi: &[f64], k: usize) -> bool {
    let mut ata = DMatrix::<f64>::zeros(3, 3);
    let mut aty = DVector::<f64>::zeros(3);
    let mut row = DVector::<f64>::zeros(3);
    for (r, &p) in readings.iter().zip(psi) {
        row[0] = 1.0;
        row[1] = p.cos();
        row[2] = p.sin();
        ata.syger(1.0, &row, &row, 1.0);
        aty.axpy(r.aux[k], &row, 1.0);
    }
    let Some(chol) = ata.cholesky() else {
        return true;
    };
    let b = chol.solve(&aty);
    let count = readings.len().max(1) as f64;
    let mean = readings.iter().map(|r| r.aux[k]).sum::<f64>() / count;
    let (mut left, mut total) = (0.0, 0.0);
    for (r, &p) in readings.iter().zip(psi) {
        let fitted = b[0] + b[1] * p.cos() + b[2] * p.sin();
        left += (r.aux[k] - fitted).powi(2);
        total += (r.aux[k] - mean).powi(2);
    }
    left >= SEPARABLE * total
}

/// The levelled joint fit: `level(m) = P u + q + K t + L(t) C a`, two
/// equations a reading sharing `C`. Returns the offsets of the `fitted`
/// inputs and each reading's field residual.
fn levelled(
    readings: &[FieldReading],
    base: &[[f64; 3]],
    psi: &[f64],
    weights: &[f64],
    tilt: [bool; 2],
    fitted: &[usize],
) -> Option<(Vec<[f64; 3]>, Vec<f64>)> {
    let columns: Vec<usize> = (0..2).filter(|&j| tilt[j]).collect();
    // Per component: cos, sin, 1, tilt terms; then per input 2 or 3.
    let per_row = 3 + columns.len();
    let per_input = if columns.is_empty() { 2 } else { 3 };
    let np = 2 * per_row + per_input * fitted.len();
    let mut ata = DMatrix::<f64>::zeros(np, np);
    let mut atb = DVector::<f64>::zeros(np);
    let rows = |r: &FieldReading, m: &[f64; 3], p: f64| {
        let t = Tilt::new(r.roll_deg, r.pitch_deg);
        let terms = [t.sin_pitch, t.sin_roll];
        let l = level(*m, r.roll_deg, r.pitch_deg).ok()?;
        let unit = [
            t.level([1.0, 0.0, 0.0]),
            t.level([0.0, 1.0, 0.0]),
            t.level([0.0, 0.0, 1.0]),
        ];
        let mut ax = DVector::<f64>::zeros(np);
        let mut ay = DVector::<f64>::zeros(np);
        let (s, c) = p.sin_cos();
        for (a, o) in [(&mut ax, 0), (&mut ay, per_row)] {
            a[o] = c;
            a[o + 1] = s;
            a[o + 2] = 1.0;
            for (i, &j) in columns.iter().enumerate() {
                a[o + 3 + i] = terms[j];
            }
        }
        for (i, &k) in fitted.iter().enumerate() {
            for j in 0..per_input {
                ax[2 * per_row + per_input * i + j] = unit[j].x * r.aux[k];
                ay[2 * per_row + per_input * i + j] = unit[j].y * r.aux[k];
            }
        }
        Some((ax, ay, [l.x, l.y]))
    };
    for ((r, m), (&p, &w)) in readings.iter().zip(base).zip(psi.iter().zip(weights)) {
        if w == 0.0 {
            continue;
        }
        let (ax, ay, l) = rows(r, m, p)?;
        ata.syger(w, &ax, &ax, 1.0);
        ata.syger(w, &ay, &ay, 1.0);
        atb.axpy(w * l[0], &ax, 1.0);
        atb.axpy(w * l[1], &ay, 1.0);
    }
    let scale = ata.trace().max(f64::MIN_POSITIVE) / np as f64;
    for k in 0..np {
        ata[(k, k)] += 1e-12 * scale;
    }
    let x = ata.cholesky()?.solve(&atb);
    let offsets = (0..fitted.len())
        .map(|i| {
            let o = 2 * per_row + per_input * i;
            [x[o], x[o + 1], if per_input == 3 { x[o + 2] } else { 0.0 }]
        })
        .collect();
    let residuals = readings
        .iter()
        .zip(base)
        .zip(psi)
        .map(|((r, m), &p)| {
            let (ax, ay, l) = rows(r, m, p)?;
            // Not hypot: it would tie the library to glibc 2.35.
            let (ex, ey) = (l[0] - ax.dot(&x), l[1] - ay.dot(&x));
            Some((ex * ex + ey * ey).sqrt())
        })
        .collect::<Option<Vec<f64>>>()?;
    Some((offsets, residuals))
}

/// The 3-D joint fit: `W m - c - R^T n - E a = 0`, homogeneous, the
/// eigenvector of the normal matrix's smallest eigenvalue; `C = W^-1 E`
/// (times the readings' scale). Returns the offsets of the `fitted` inputs
/// and each reading's algebraic residual.
fn body(
    readings: &[FieldReading],
    base: &[[f64; 3]],
    psi: &[f64],
    weights: &[f64],
    fitted: &[usize],
) -> Option<(Vec<[f64; 3]>, Vec<f64>)> {
    let (sum, count) = base
        .iter()
        .zip(weights)
        .filter(|(_, &w)| w > 0.0)
        .fold((0.0, 0usize), |(s, k), (m, _)| {
            (s + m.iter().map(|x| x * x).sum::<f64>(), k + 1)
        });
    let scale = (sum / count.max(1) as f64).sqrt();
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    let np = 15 + 3 * fitted.len();
    let rows = |r: &FieldReading, m: &[f64; 3], p: f64| {
        let rt = earth_to_body(p, r.pitch_deg.to_radians(), r.roll_deg.to_radians());
        let m = m.map(|x| x / scale);
        (0..3)
            .map(|k| {
                let mut a = DVector::<f64>::zeros(np);
                for j in 0..3 {
                    a[3 * k + j] = m[j];
                    a[12 + j] = -rt[k][j];
                }
                a[9 + k] = -1.0;
                for (i, &input) in fitted.iter().enumerate() {
                    a[15 + 3 * i + k] = -r.aux[input] / scale;
                }
                a
            })
            .collect::<Vec<_>>()
    };
    let mut normal = DMatrix::<f64>::zeros(np, np);
    for ((r, m), (&p, &w)) in readings.iter().zip(base).zip(psi.iter().zip(weights)) {
        if w == 0.0 {
            continue;
        }
        for a in rows(r, m, p) {
            normal.syger(w, &a, &a, 1.0);
        }
    }
    let eig = SymmetricEigen::new(normal);
    let v = eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned();
    let w = nalgebra::Matrix3::from_row_slice(&v.as_slice()[..9]);
    let w_inv = w.try_inverse()?;
    let offsets = (0..fitted.len())
        .map(|i| {
            let e = nalgebra::Vector3::new(v[15 + 3 * i], v[16 + 3 * i], v[17 + 3 * i]);
            let c = w_inv * e;
            [c[0], c[1], c[2]]
        })
        .collect::<Vec<_>>();
    if !offsets.iter().flatten().all(|x| x.is_finite()) {
        return None;
    }
    let residuals = readings
        .iter()
        .zip(base)
        .zip(psi)
        .map(|((r, m), &p)| {
            rows(r, m, p)
                .iter()
                .map(|a| a.dot(&v).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    Some((offsets, residuals))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{vehicle_draw, VehicleConfig};

    /// A car's readings with a field of `c` per unit of an input that
    /// follows `profile(i)`.
    fn readings(
        cfg: &VehicleConfig,
        c: [f64; 3],
        profile: impl Fn(usize) -> f64,
    ) -> (Vec<FieldReading>, Vec<f64>) {
        let s = vehicle_draw(cfg, 7);
        let r = s
            .training
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let a = profile(i);
                let mag = [
                    x.mag[0] + c[0] * a,
                    x.mag[1] + c[1] * a,
                    x.mag[2] + c[2] * a,
                ];
                FieldReading {
                    mag,
                    roll_deg: x.roll_deg,
                    pitch_deg: x.pitch_deg,
                    levelled: level(mag, x.roll_deg, x.pitch_deg).unwrap(),
                    aux: [a, 0.0, 0.0, 0.0],
                }
            })
            .collect();
        let psi = s
            .training
            .iter()
            .map(|x| x.reference_deg.to_radians())
            .collect();
        (r, psi)
    }

    fn noise_free(cfg: VehicleConfig) -> VehicleConfig {
        VehicleConfig {
            noise_sd: 0.0,
            reference_noise_deg: 0.0,
            tilt_noise_deg: 0.0,
            ..cfg
        }
    }

    /// A profile that does not follow the heading.
    fn current(i: usize) -> f64 {
        10.0 + 8.0 * ((i as f64) * 0.37).sin() + 5.0 * ((i as f64) * 0.011).cos()
    }

    #[test]
    fn every_form_recovers_the_offset_per_unit() {
        let c = [0.03, -0.02, 0.05];
        // Exact where the model is (level, 3-D); the tilt terms are exact
        // to first order in the tilt only.
        for (cfg, tol, tol_z) in [
            (noise_free(VehicleConfig::car(0.0, 0.0)), 1e-9, None),
            (noise_free(VehicleConfig::car(3.0, 0.0)), 1e-4, Some(5e-3)),
            (noise_free(VehicleConfig::boat(0.0)), 1e-9, Some(1e-9)),
        ] {
            let (r, psi) = readings(&cfg, c, current);
            let t: Vec<[f64; 2]> = r
                .iter()
                .map(|r| super::super::tilt_terms(r.roll_deg, r.pitch_deg))
                .collect();
            let variant = Variant::for_tilt(&t);
            let got = fit(&r, &psi, 1, variant, None);
            assert_eq!(got.states, [AuxState::Fitted], "{variant:?}");
            let g = got.offsets.per_unit[0];
            assert!(
                (g[0] - c[0]).abs() < tol && (g[1] - c[1]).abs() < tol,
                "{variant:?} {g:?}"
            );
            match tol_z {
                Some(tol_z) => assert!((g[2] - c[2]).abs() < tol_z, "{variant:?} {g:?}"),
                None => assert_eq!(g[2], 0.0),
            }
        }
    }

    #[test]
    fn a_constant_or_heading_bound_input_is_not_fitted() {
        let cfg = VehicleConfig::car(0.0, 0.0);
        let (r, psi) = readings(&cfg, [0.03, 0.0, 0.0], |_| 12.0);
        let variant = Variant::Levelled { tilt: [false; 2] };
        let got = fit(&r, &psi, 1, variant, None);
        assert_eq!(got.states, [AuxState::Constant]);
        assert_eq!(got.offsets.per_unit[0], [0.0; 3]);
        let prior = AuxOffsets {
            per_unit: vec![[0.1, 0.2, 0.3]],
        };
        let kept = fit(&r, &psi, 1, variant, Some(&prior));
        assert_eq!(kept.states, [AuxState::Kept]);
        assert_eq!(kept.offsets, prior);
        // Braking into the same turn: the input follows the heading.
        let s = vehicle_draw(&cfg, 7);
        let (r, psi) = readings(&cfg, [0.03, 0.0, 0.0], |i| {
            10.0 * s.training[i].true_deg.to_radians().cos()
        });
        let got = fit(&r, &psi, 1, variant, None);
        assert_eq!(got.states, [AuxState::NotSeparable]);
    }

    #[test]
    fn stationary_readings_fix_the_offsets_without_a_reference() {
        let c = [0.03, -0.02, 0.05];
        let m0 = [2.1, -0.7, 2.4];
        let mut rng = crate::rng::Rng::new(3);
        let r: Vec<FieldReading> = (0..200)
            .map(|i| {
                let a = 10.0 + 30.0 * ((i as f64) * 0.05).sin().abs();
                let mag = [0, 1, 2].map(|j| m0[j] + c[j] * a + 0.01 * rng.normal());
                FieldReading {
                    mag,
                    roll_deg: 1.0,
                    pitch_deg: -2.0,
                    levelled: level(mag, 1.0, -2.0).unwrap(),
                    aux: [a, 1.0, 0.0, 0.0],
                }
            })
            .collect();
        let got = stationary(&r, 2, None).unwrap();
        assert_eq!(got.states, [AuxState::Fitted, AuxState::Constant]);
        for j in 0..3 {
            assert!((got.offsets.per_unit[0][j] - c[j]).abs() < 1e-3, "{got:?}");
        }
        // A turn is not stationary.
        let (turning, _) = readings(&VehicleConfig::car(0.0, 0.0), c, current);
        assert!(stationary(&turning, 1, None).is_none());
    }
}
