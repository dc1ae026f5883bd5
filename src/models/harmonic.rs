//! The harmonic (Fourier) series of the correction: the classical deviation
//! card.
//!
//! Bowditch's "swinging" writes the correction as `A + B sin h + C cos h +
//! D sin 2h + E cos 2h`; higher orders follow the same pattern. The series
//! is linear in its coefficients, so each fit is one weighted least-squares
//! solve. It needs fewer samples than the network, and at order 4 it is the
//! pipeline's stiff pre-fit, which settles the weights before a network
//! sees the data.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::{check_kind, check_offset, Correction, HeadingCorrection, Model, Stored, TrainData};
use crate::angle::wrap_pi;
use crate::config::{Config, ModelKind, MAX_HARMONIC_ORDER};
use crate::error::Error;

/// Most coefficients a series has.
const MAX_COEFFICIENTS: usize = 2 * MAX_HARMONIC_ORDER as usize + 1;
/// Most solves before each run scan while reweighting.
const ROUNDS: usize = 40;

/// Order of the robust harmonic pre-fit. It is stiff on purpose: a 6th
/// order follows disturbed stretches where they outnumber the clean samples
/// locally, and on the paper's protocol at 40 % disturbed data the
/// network's worst draws then end several times worse, while at 6.25 % the
/// stiffer start costs nothing measurable (`examples/paper_tables` prints
/// both levels).
pub(crate) const PREFIT_ORDER: usize = 4;

/// Coefficients of `c0 + sum_k (a_k cos kx + b_k sin kx)`, x in radians.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Coefficients", into = "Coefficients")]
pub(crate) struct Harmonic {
    /// `[c0, a_1, b_1, a_2, b_2, ...]`.
    coefficients: Vec<f64>,
}

/// The model file's form of [`Harmonic`].
#[derive(Serialize, Deserialize)]
struct Coefficients {
    coefficients: Vec<f64>,
}

impl TryFrom<Coefficients> for Harmonic {
    type Error = String;

    fn try_from(c: Coefficients) -> Result<Self, String> {
        let n = c.coefficients.len();
        if n < 3 || n.is_multiple_of(2) || n > MAX_COEFFICIENTS {
            return Err(format!(
                "harmonic series has {n} coefficients, expected 2 * order + 1"
            ));
        }
        if !c.coefficients.iter().all(|c| c.is_finite()) {
            return Err("harmonic series has a non-finite coefficient".into());
        }
        Ok(Harmonic {
            coefficients: c.coefficients,
        })
    }
}

impl From<Harmonic> for Coefficients {
    fn from(h: Harmonic) -> Self {
        Coefficients {
            coefficients: h.coefficients,
        }
    }
}

impl Harmonic {
    /// Order of the series (highest multiple of the heading).
    pub(crate) fn order(&self) -> usize {
        (self.coefficients.len() - 1) / 2
    }

    /// Value and derivative at angle `x` (radians).
    pub(crate) fn eval_with_slope(&self, x: f64) -> (f64, f64) {
        let (s, c) = x.sin_cos();
        with_basis(self.coefficients.len(), |basis| {
            fill_basis(c, s, basis);
            self.slope_sums(basis)
        })
    }

    /// The value and the derivative from the basis at the angle.
    fn slope_sums(&self, basis: &[f64]) -> (f64, f64) {
        let mut y = self.coefficients[0];
        let mut dy = 0.0;
        for k in 1..=self.order() {
            let (ck, sk) = (basis[2 * k - 1], basis[2 * k]);
            let (a, b) = (self.coefficients[2 * k - 1], self.coefficients[2 * k]);
            y += a * ck + b * sk;
            dy += k as f64 * (b * ck - a * sk);
        }
        (y, dy)
    }

    /// Evaluates the series at the angle whose cosine and sine are given.
    pub(crate) fn eval(&self, cos_x: f64, sin_x: f64) -> f64 {
        with_basis(self.coefficients.len(), |basis| {
            fill_basis(cos_x, sin_x, basis);
            basis
                .iter()
                .zip(&self.coefficients)
                .map(|(b, c)| b * c)
                .sum()
        })
    }
}

/// Basis values a series up to order 8 needs: room on the stack that
/// costs little to clear (the largest order's 129 values cost a clear of a
/// kilobyte per sample, a tenth of a large window's reweighting).
const SMALL_BASIS: usize = 17;

/// `f` on zeroed room for `p` basis values.
#[inline]
fn with_basis<T>(p: usize, f: impl FnOnce(&mut [f64]) -> T) -> T {
    if p <= SMALL_BASIS {
        f(&mut [0.0; SMALL_BASIS][..p])
    } else {
        f(&mut [0.0; MAX_COEFFICIENTS][..p])
    }
}

/// Writes `[1, cos x, sin x, cos 2x, sin 2x, ...]` into `out` by the angle
/// addition recurrence (no further trigonometric calls).
fn fill_basis(cos_x: f64, sin_x: f64, out: &mut [f64]) {
    out[0] = 1.0;
    let (mut ck, mut sk) = (1.0, 0.0);
    let mut j = 1;
    while j + 1 < out.len() {
        let c_next = ck * cos_x - sk * sin_x;
        sk = sk * cos_x + ck * sin_x;
        ck = c_next;
        out[j] = ck;
        out[j + 1] = sk;
        j += 2;
    }
}

/// Weighted least-squares fit of a series of `order` to `target` at the
/// angles given by their cosines and sines, with a tiny ridge for
/// conditioning. `None` if the normal equations are singular.
pub(crate) fn fit_series(
    cos: &[f64],
    sin: &[f64],
    target: &[f64],
    weights: &[f64],
    order: usize,
) -> Option<Harmonic> {
    normal_solve(cos, sin, target, weights, order, 0..cos.len())
}

/// [`fit_series`] on the samples `at` alone (the others weighted 0,
/// without a copy of the weights that says so).
fn normal_solve(
    cos: &[f64],
    sin: &[f64],
    target: &[f64],
    weights: &[f64],
    order: usize,
    at: impl Iterator<Item = usize>,
) -> Option<Harmonic> {
    let p = 2 * order + 1;
    // The pre-fit's order 4 with its size known to the compiler, so that
    // a sample's short rows of products unroll (a tenth of the pre-fit's
    // time went to their loop and bounds checks); the same sums.
    const PREFIT: usize = 2 * PREFIT_ORDER + 1;
    let (atb, lower) = if p == PREFIT {
        normal_equations::<PREFIT>(cos, sin, target, weights, p, at)
    } else {
        normal_equations::<0>(cos, sin, target, weights, p, at)
    };
    let mut ata = DMatrix::<f64>::from_fn(p, p, |a, b| lower[a.max(b) * p + a.min(b)]);
    for a in 0..p {
        ata[(a, a)] += 1e-9 * (1.0 + ata[(a, a)]);
    }
    let chol = ata.cholesky()?;
    let x = chol.solve(&atb);
    Some(Harmonic {
        coefficients: x.iter().copied().collect(),
    })
}

/// The weighted normal equations of a series with `p` coefficients over
/// the samples `at`: `A^T b`, and `A^T A`'s lower triangle row by row, each
/// row's entries adjacent, so that a sample's products run down a row in
/// one loop. `P`, when not 0, is `p` known at compile time.
fn normal_equations<const P: usize>(
    cos: &[f64],
    sin: &[f64],
    target: &[f64],
    weights: &[f64],
    p: usize,
    at: impl Iterator<Item = usize>,
) -> (DVector<f64>, Vec<f64>) {
    let p = if P > 0 { P } else { p };
    let (mut atb, mut basis, mut lower) = (vec![0.0; p], vec![0.0; p], vec![0.0; p * p]);
    let (atb_p, basis, lower_p) = (&mut atb[..p], &mut basis[..p], &mut lower[..p * p]);
    for i in at {
        let w = weights[i];
        if w == 0.0 {
            continue;
        }
        fill_basis(cos[i], sin[i], basis);
        for a in 0..p {
            let wa = w * basis[a];
            atb_p[a] += wa * target[i];
            let row = &mut lower_p[a * p..a * p + a + 1];
            for (x, &b) in row.iter_mut().zip(&basis[..=a]) {
                *x += wa * b;
            }
        }
    }
    (DVector::from_vec(atb), lower)
}

/// The harmonic model in training.
pub(crate) struct HarmonicFit {
    order: usize,
    series: Option<Harmonic>,
}

impl HarmonicFit {
    /// A series of `order`, not yet fitted.
    pub(crate) fn new(order: usize) -> Self {
        HarmonicFit {
            order,
            series: None,
        }
    }

    /// One solve, on the samples of reweighting round `round`
    /// ([`super::fit_indices`]).
    fn solve(&self, data: &TrainData, weights: &[f64], round: usize) -> Option<Harmonic> {
        normal_solve(
            &data.cos,
            &data.sin,
            &data.correction,
            weights,
            self.order,
            super::fit_indices(data.len(), round),
        )
    }
}

impl Model for HarmonicFit {
    fn min_samples(&self) -> usize {
        2 * self.order + 1
    }

    fn describe(&self) -> String {
        format!("a harmonic series of order {}", self.order)
    }

    fn needs_prefit(&self) -> bool {
        false
    }

    fn rounds_per_scan(&self) -> usize {
        ROUNDS
    }

    fn fit(&mut self, data: &TrainData, weights: &[f64], _sigma: f64) -> Result<usize, Error> {
        self.series = Some(self.solve(data, weights, 0).ok_or_else(|| {
            Error::TrainingFailed(
                "the harmonic fit is singular (too few distinct headings for its order)".into(),
            )
        })?);
        Ok(1)
    }

    /// A singular refit (the weights left too few distinct headings) keeps
    /// the previous series; the gates then refuse the training.
    fn refit(&mut self, data: &TrainData, weights: &[f64], _sigma: f64, round: usize) -> usize {
        if let Some(s) = self.solve(data, weights, round) {
            self.series = Some(s);
        }
        1
    }

    fn fold_fit(&self, data: &TrainData, weights: &[f64], _sigma: f64) -> Option<Box<dyn Model>> {
        let series = self.solve(data, weights, 0)?;
        Some(Box::new(HarmonicFit {
            order: self.order,
            series: Some(series),
        }))
    }

    fn residual(&self, data: &TrainData, i: usize) -> f64 {
        let y = self
            .series
            .as_ref()
            .map_or(0.0, |s| s.eval(data.cos[i], data.sin[i]));
        wrap_pi(data.correction[i] - y)
    }

    fn residuals(&self, data: &TrainData, out: &mut [f64]) {
        for (i, r) in out.iter_mut().enumerate() {
            let y = self
                .series
                .as_ref()
                .map_or(0.0, |s| s.eval(data.cos[i], data.sin[i]));
            *r = wrap_pi(data.correction[i] - y);
        }
    }

    fn correction(&self, offset_deg: f64) -> Result<Correction, Error> {
        let harmonic = self
            .series
            .clone()
            .filter(|h| h.coefficients.iter().all(|c| c.is_finite()))
            .ok_or_else(|| Error::TrainingFailed("the harmonic fit is not usable".into()))?;
        Ok(Correction(Stored::Harmonic(Trained {
            offset_deg,
            harmonic,
        })))
    }
}

/// The trained model: `offset + series(h)`, the series in radians.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Trained {
    /// Constant part of the correction, degrees.
    offset_deg: f64,
    /// The fitted series.
    harmonic: Harmonic,
}

impl HeadingCorrection for Trained {
    fn eval_deg(&self, compass_deg: f64) -> (f64, f64) {
        let (y, dy) = self.harmonic.eval_with_slope(compass_deg.to_radians());
        (self.offset_deg + y.to_degrees(), dy)
    }

    fn offset_deg(&self) -> f64 {
        self.offset_deg
    }

    fn check(&self, config: &Config) -> Result<(), String> {
        check_kind(config, ModelKind::Harmonic)?;
        check_offset(self.offset_deg)?;
        if self.harmonic.order() != config.harmonic_order as usize {
            return Err(format!(
                "harmonic series has order {} but its config says {}",
                self.harmonic.order(),
                config.harmonic_order
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_series_with_its_slope() {
        let xs: Vec<f64> = (0..360).map(|i| (i as f64).to_radians()).collect();
        let cos: Vec<f64> = xs.iter().map(|x| x.cos()).collect();
        let sin: Vec<f64> = xs.iter().map(|x| x.sin()).collect();
        let truth = |x: f64| 0.1 + 0.3 * x.cos() - 0.2 * (2.0 * x).sin();
        let target: Vec<f64> = xs.iter().map(|&x| truth(x)).collect();
        let fit = fit_series(&cos, &sin, &target, &vec![1.0; 360], 3).unwrap();
        assert_eq!(fit.order(), 3);
        for &x in &xs {
            let (y, dy) = fit.eval_with_slope(x);
            assert!((y - truth(x)).abs() < 1e-6);
            assert!((fit.eval(x.cos(), x.sin()) - y).abs() < 1e-12);
            let want = -0.3 * x.sin() - 0.4 * (2.0 * x).cos();
            assert!((dy - want).abs() < 1e-5, "{dy} vs {want}");
        }
    }

    #[test]
    fn refuses_bad_coefficient_lists() {
        for bad in [
            serde_json::json!({"coefficients": [1.0, 2.0]}),
            serde_json::json!({"coefficients": [1.0, 2.0, null]}),
            serde_json::json!({"coefficients": vec![0.0; 67]}),
        ] {
            assert!(serde_json::from_value::<Harmonic>(bad).is_err());
        }
        let ok = serde_json::json!({"coefficients": [1.0, 2.0, 3.0]});
        assert_eq!(serde_json::from_value::<Harmonic>(ok).unwrap().order(), 1);
    }
}
