//! The physical deviation model, used to find the disturbed samples.
//!
//! A levelled compass with hard iron `q`, soft iron and scale factors `P`
//! (any 2x2 matrix, which also absorbs declination) measures a horizontal
//! field along `P u(psi) + q`, where `u(psi) = (cos psi, sin psi)` and `psi`
//! is the true heading; the compass heading `psi_c` is that direction. So
//! every clean sample satisfies, up to noise,
//!
//! `sin psi_c (p11 c + p12 s + q1) - cos psi_c (p21 c + p22 s + q2) = 0`,
//!
//! which is linear and homogeneous in the six unknowns: five samples fix
//! them. The model is exact for the paper's sensor and close for any rigid
//! installation, with five free parameters where a harmonic series has
//! nine or thirteen, so a consensus of random five-sample subsets finds the
//! clean majority even where disturbed stretches outnumber clean samples
//! locally. The network and the harmonic series are then fitted on the
//! samples it keeps; they, not this model, carry the calibration, since a
//! real installation also has effects this model lacks.

use nalgebra::{Matrix6, SymmetricEigen, Vector6};

use crate::cpu::{multiversion, Level};
use crate::robust::consensus::Consensus;

/// Random five-sample subsets the consensus tries.
const TRIALS: usize = 300;
/// Most samples a candidate is scored on.
const SCORED: usize = 2000;
/// Fixed seed: the same data give the same consensus.
const SEED: u64 = 0x1e0_f1e1d;

/// `P` (row-major) and `q` of the model, up to a common scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct IronModel {
    theta: Vector6<f64>,
}

impl IronModel {
    /// Direction of the predicted measured field at true heading `(c, s)`.
    fn field(&self, c: f64, s: f64) -> (f64, f64) {
        let t = &self.theta;
        (t[0] * c + t[1] * s + t[4], t[2] * c + t[3] * s + t[5])
    }

    /// Compass-heading residual (radians, measured minus predicted) of a
    /// sample with compass heading `(cc, sc)` and true heading `(c, s)`.
    pub(crate) fn residual(&self, cc: f64, sc: f64, c: f64, s: f64) -> f64 {
        let (wx, wy) = self.field(c, s);
        crate::angle::atan2(sc * wx - cc * wy, cc * wx + sc * wy)
    }

    /// The model through five samples' equation rows exactly: their null
    /// vector by Gaussian elimination with full pivoting, a few dozen
    /// operations where the eigen-decomposition of [`IronModel::fit`]
    /// iterates (it was a sixth of the consensus). With fewer rows, or
    /// rows that do not fix the model to within rounding, it is
    /// [`IronModel::fit`]'s.
    fn through(rows: &[[f64; 6]]) -> Option<IronModel> {
        const RANK: usize = 5;
        if rows.len() != RANK {
            return IronModel::fit(rows.iter().map(|&r| (r, 1.0)));
        }
        let mut a: [[f64; 6]; RANK] = std::array::from_fn(|i| rows[i]);
        let scale = a.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        // `col[k]`: the unknown eliminated at step k; the one left over is
        // free.
        let mut col = [0usize, 1, 2, 3, 4, 5];
        for k in 0..RANK {
            let (mut pi, mut pj, mut best) = (k, k, 0.0);
            for (i, row) in a.iter().enumerate().skip(k) {
                for (j, x) in row.iter().enumerate().skip(k) {
                    if x.abs() > best {
                        (pi, pj, best) = (i, j, x.abs());
                    }
                }
            }
            if best <= 1e-12 * scale || !best.is_finite() {
                return IronModel::fit(rows.iter().map(|&r| (r, 1.0)));
            }
            a.swap(k, pi);
            for row in a.iter_mut() {
                row.swap(k, pj);
            }
            col.swap(k, pj);
            for i in k + 1..RANK {
                let f = a[i][k] / a[k][k];
                for j in k..6 {
                    a[i][j] -= f * a[k][j];
                }
            }
        }
        // The free unknown is 1; back-substitute the rest.
        let mut x = [0.0; 6];
        x[RANK] = 1.0;
        for k in (0..RANK).rev() {
            let mut sum = a[k][RANK];
            for j in k + 1..RANK {
                sum += a[k][j] * x[j];
            }
            x[k] = -sum / a[k][k];
        }
        let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut theta = Vector6::zeros();
        for k in 0..6 {
            theta[col[k]] = x[k] / norm;
        }
        theta
            .iter()
            .all(|x| x.is_finite())
            .then_some(IronModel { theta })
    }

    /// Weighted algebraic least-squares fit: the unit six-vector that
    /// minimises the weighted squared equation errors.
    fn fit(weighted_rows: impl IntoIterator<Item = ([f64; 6], f64)>) -> Option<IronModel> {
        let mut ata = Matrix6::<f64>::zeros();
        for (r, w) in weighted_rows {
            if w == 0.0 {
                continue;
            }
            let v = Vector6::from_row_slice(&r);
            ata += w * v * v.transpose();
        }
        let eig = SymmetricEigen::new(ata);
        let k = eig.eigenvalues.imin();
        let theta = eig.eigenvectors.column(k).into_owned();
        theta
            .iter()
            .all(|x| x.is_finite())
            .then_some(IronModel { theta })
    }
}

/// The equation row of a sample: compass heading `(cc, sc)`, true `(c, s)`.
fn row(cc: f64, sc: f64, c: f64, s: f64) -> [f64; 6] {
    [sc * c, sc * s, -cc * c, -cc * s, sc, -cc]
}

/// Residuals of every sample, with the model's sign fixed so that most
/// samples point along, not against, the predicted field.
fn residuals(model: &mut IronModel, pairs: impl Iterator<Item = (f64, f64, f64, f64)>) -> Vec<f64> {
    let mut r: Vec<f64> = pairs
        .map(|(cc, sc, c, s)| model.residual(cc, sc, c, s))
        .collect();
    let along = r
        .iter()
        .filter(|x| x.abs() < std::f64::consts::FRAC_PI_2)
        .count();
    if 2 * along < r.len() {
        model.theta = -model.theta;
        for x in r.iter_mut() {
            *x = crate::angle::wrap_pi(*x + std::f64::consts::PI);
        }
    }
    r
}

/// Samples as a candidate's scoring reads them: compass cosines and sines
/// (`cc`, `sc`) and reference ones (`c`, `s`), column by column, so that a
/// block of samples loads as vectors.
#[derive(Debug, Default)]
struct Scored {
    cc: Vec<f64>,
    sc: Vec<f64>,
    c: Vec<f64>,
    s: Vec<f64>,
}

impl Scored {
    fn from_pairs(pairs: impl Iterator<Item = (f64, f64, f64, f64)>) -> Self {
        let mut scored = Scored::default();
        for (cc, sc, c, s) in pairs {
            scored.cc.push(cc);
            scored.sc.push(sc);
            scored.c.push(c);
            scored.s.push(s);
        }
        scored
    }
}

/// Samples a candidate's scoring takes at a time: their terms computed
/// side by side, then added in order.
const LANES: usize = 8;

multiversion! {
    /// `sum min(r^2, tau2)` over the residuals [`residuals`] gives for the
    /// `scored` samples (and its sign fix of `model`), to the bit. One pass:
    /// the sign fix is known only at the end, so both signs' sums are kept (a
    /// sample inside `tau` for one sign is outside it for the other); it stops
    /// once both reach `bound` (the candidate then loses the consensus,
    /// whatever its sign), checked every [`LANES`] samples. Each block's
    /// terms are computed branch-free side by side (eight wide with AVX-512,
    /// four with AVX2, the same operations in each lane), and added to the
    /// sums one by one in the samples' order, so the sums are those of a
    /// sample-by-sample loop.
    fn truncated_cost(model: &mut IronModel, scored: &Scored, tau2: f64, bound: f64) -> f64 = truncated_cost_inline;
}

#[inline(always)]
fn truncated_cost_inline(model: &mut IronModel, scored: &Scored, tau2: f64, bound: f64) -> f64 {
    let n = scored.cc.len();
    let (cc, sc, c, s) = (
        &scored.cc[..n],
        &scored.sc[..n],
        &scored.c[..n],
        &scored.s[..n],
    );
    let term = Term::new(model, tau2);
    let (mut along, mut kept, mut turned) = (0usize, 0.0, 0.0);
    let mut start = 0;
    while start < n {
        let m = LANES.min(n - start);
        let (mut k, mut t, mut a) = ([0.0; LANES], [0.0; LANES], [false; LANES]);
        if m == LANES {
            for l in 0..LANES {
                let i = start + l;
                (k[l], t[l], a[l]) = term.of(cc[i], sc[i], c[i], s[i]);
            }
        } else {
            for l in 0..m {
                let i = start + l;
                (k[l], t[l], a[l]) = term.of(cc[i], sc[i], c[i], s[i]);
            }
        }
        for l in 0..m {
            kept += k[l];
            turned += t[l];
            along += usize::from(a[l]);
        }
        start += m;
        if kept >= bound && turned >= bound {
            return kept.min(turned);
        }
    }
    if 2 * along < n {
        model.theta = -model.theta;
        turned
    } else {
        kept
    }
}

/// One sample's part of [`truncated_cost`]: what it adds to the cost as
/// the model is and with its sign turned, and whether its residual lies
/// within a quarter turn (the sign fix's count).
struct Term {
    theta: Vector6<f64>,
    tau2: f64,
    /// Beyond this `|cross| / dot` a residual is surely past `tau`
    /// (`atan`'s rounding allowed for); infinite when `tau` is not below a
    /// quarter turn.
    beyond: f64,
}

impl Term {
    fn new(model: &IronModel, tau2: f64) -> Self {
        let tau = tau2.sqrt();
        let beyond = if tau < 1.5 {
            (tau * (1.0 + 1e-9) + 1e-12).tan()
        } else {
            f64::INFINITY
        };
        Term {
            theta: model.theta,
            tau2,
            beyond,
        }
    }

    /// For compass heading `(cc, sc)` and true heading `(c, s)`: the terms
    /// [`residuals`]' residual gives, `min(r^2, tau2)` for the model and
    /// for its sign turned (`tau2` wherever the residual is surely beyond
    /// `tau`), branch-free.
    #[inline(always)]
    fn of(&self, cc: f64, sc: f64, c: f64, s: f64) -> (f64, f64, bool) {
        use std::f64::consts::{FRAC_PI_2, PI, TAU};
        let (t, tau2, beyond) = (&self.theta, self.tau2, self.beyond);
        // The sample's cross and dot products with the predicted field:
        // its residual is atan2(cross, dot).
        let (wx, wy) = (t[0] * c + t[1] * s + t[4], t[2] * c + t[3] * s + t[5]);
        let (cross, dot) = (sc * wx - cc * wy, cc * wx + sc * wy);
        let outside =
            |facing: f64| beyond.is_finite() && (facing < 0.0 || cross.abs() > beyond * facing);
        let (out_kept, out_turned) = (outside(dot), outside(-dot));
        let r = crate::angle::atan2(cross, dot);
        // The sign fix counts the residuals inside a quarter turn: those
        // with a clearly positive dot, and where atan2 could round to a
        // quarter turn, as atan2 says.
        let along = if cross.abs() < 1e10 * dot.abs() {
            dot > 0.0
        } else {
            r.abs() < FRAC_PI_2
        };
        let kept = if out_kept { tau2 } else { (r * r).min(tau2) };
        // wrap_pi(r + pi): r + pi lies in [0, 2 pi], one turn off at most.
        let r_turned = r + PI;
        let r_turned = if r_turned >= PI {
            r_turned - TAU
        } else {
            r_turned
        };
        let turned = if out_turned {
            tau2
        } else {
            (r_turned * r_turned).min(tau2)
        };
        (kept, turned, along)
    }
}

/// The consensus model of samples whose compass headings have cosines
/// `cos` and sines `sin` and whose reference headings are `reference(i)`
/// (radians), refined by Tukey reweighting, and each sample's weight under
/// it (0 = disturbed). `sigma` is a rough noise scale (radians) for the
/// consensus threshold; `floor` the smallest noise scale assumed. `None`
/// with fewer than ten samples or when no subset gives a usable model.
pub(crate) fn consensus_weights(
    cos: &[f64],
    sin: &[f64],
    reference: impl Fn(usize) -> f64,
    sigma: f64,
    floor: f64,
) -> Option<Vec<f64>> {
    let n = cos.len();
    if n < 10 {
        return None;
    }
    // Compass and reference cosine and sine; the compass's are the
    // caller's, the reference's made where needed.
    let pair = |i: usize| {
        let (s, c) = reference(i).sin_cos();
        (cos[i], sin[i], c, s)
    };
    // Each sample's equation row, made where it is needed (six products).
    let row_of = |&(cc, sc, c, s): &(f64, f64, f64, f64)| row(cc, sc, c, s);
    let tau2 = (3.0 * sigma).max(1e-9).powi(2);
    // Candidates are scored on an evenly strided subset of a large window.
    let stride = n.div_ceil(SCORED).max(1);
    let scored = Scored::from_pairs((0..n).step_by(stride).map(pair));
    let consensus = Consensus {
        subset_size: 5,
        trials: TRIALS,
        seed: SEED,
        tau2,
    };
    let model = consensus.best_by_cost(
        n,
        |subset| {
            let mut rows = [[0.0; 6]; 5];
            for (r, &i) in rows.iter_mut().zip(subset) {
                *r = row_of(&pair(i));
            }
            IronModel::through(&rows[..subset.len().min(5)])
        },
        |model, bound| truncated_cost(Level::best(), model, &scored, tau2, bound),
    )?;
    // The pairs of the samples the refits see, made once.
    let refitted = crate::solve::subset::fit_stride(n);
    let fitted: Vec<(f64, f64, f64, f64)> = (0..n).step_by(refitted).map(pair).collect();
    let pairs = |every: usize| -> Box<dyn Iterator<Item = (f64, f64, f64, f64)> + '_> {
        if every == refitted {
            Box::new(fitted.iter().copied())
        } else {
            Box::new((0..n).step_by(every).map(pair))
        }
    };
    consensus.refine(
        n,
        model,
        |every, weights| {
            IronModel::fit(
                pairs(every)
                    .map(|p| row_of(&p))
                    .zip(weights.iter().copied()),
            )
        },
        |model, every| residuals(model, pairs(every)),
        floor,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{paper_draw, SimConfig};

    /// [`consensus_weights`] of compass and reference headings in radians.
    fn weights_of(compass: &[f64], reference: &[f64], sigma: f64, floor: f64) -> Option<Vec<f64>> {
        let (sin, cos): (Vec<f64>, Vec<f64>) = compass.iter().map(|a| a.sin_cos()).unzip();
        consensus_weights(&cos, &sin, |i| reference[i], sigma, floor)
    }

    /// At the paper's 960 samples, and in a window of 120,000 where the
    /// refits see every 3rd sample and the weights are every sample's.
    #[test]
    fn keeps_the_clean_majority_of_a_heavily_disturbed_draw() {
        for samples in [960, 120_000] {
            keeps_the_clean_majority_of(samples);
        }
    }

    fn keeps_the_clean_majority_of(samples: usize) {
        let cfg = SimConfig {
            samples,
            ..SimConfig::paper(0.40)
        };
        let s = paper_draw(&cfg, 2002);
        let compass: Vec<f64> = s
            .training
            .iter()
            .map(|x| x.compass_deg.to_radians())
            .collect();
        let reference: Vec<f64> = s
            .training
            .iter()
            .map(|x| x.reference_deg.to_radians())
            .collect();
        let w = weights_of(&compass, &reference, 0.05, 1e-4).unwrap();
        let clean = s.training.iter().filter(|x| !x.disturbed).count();
        let kept_clean = s
            .training
            .iter()
            .zip(&w)
            .filter(|(x, &w)| !x.disturbed && w > 0.0)
            .count();
        assert!(kept_clean * 100 >= clean * 97, "{kept_clean} of {clean}");
        // A disturbance along the field leaves the heading alone; those that
        // turn it by more than five noise sigmas (0.035 of a unit field is
        // two degrees) must go.
        let offset = |x: &crate::sim::SimSample| {
            let clean = s
                .errors
                .compass_of(s.errors.measure(x.true_deg, [0.0, 0.0]));
            crate::angle::wrap_180(x.compass_deg - clean).abs()
        };
        let harmful: Vec<f64> = s
            .training
            .iter()
            .zip(&w)
            .filter(|(x, _)| x.disturbed && offset(x) > 10.0)
            .map(|(_, &w)| w)
            .collect();
        let kept = harmful.iter().filter(|&&w| w > 0.0).count();
        assert!(harmful.len() > 100, "{}", harmful.len());
        assert!(kept * 50 < harmful.len(), "{kept} of {}", harmful.len());
    }

    /// Compass and true headings' cosines and sines of a disturbed paper
    /// draw, as the consensus sees them.
    fn paper_pairs(seed: u64) -> Vec<(f64, f64, f64, f64)> {
        let s = paper_draw(&SimConfig::paper(0.25), seed);
        s.training
            .iter()
            .map(|x| {
                let (sc, cc) = x.compass_deg.to_radians().sin_cos();
                let (st, ct) = x.reference_deg.to_radians().sin_cos();
                (cc, sc, ct, st)
            })
            .collect()
    }

    /// The equation rows of five samples drawn from `pairs`.
    fn random_five(pairs: &[(f64, f64, f64, f64)], rng: &mut crate::rng::Rng) -> Vec<[f64; 6]> {
        (0..5)
            .map(|_| {
                let (cc, sc, c, s) = pairs[rng.below(pairs.len())];
                row(cc, sc, c, s)
            })
            .collect()
    }

    /// The exact five-sample model is the eigen-decomposition's, up to
    /// sign and rounding, and falls back to it for fewer samples.
    #[test]
    fn five_samples_fix_the_model_the_eigen_decomposition_gives() {
        let pairs = paper_pairs(3003);
        let mut rng = crate::rng::Rng::new(8);
        for _ in 0..200 {
            let rows = random_five(&pairs, &mut rng);
            let (Some(exact), Some(eigen)) = (
                IronModel::through(&rows),
                IronModel::fit(rows.iter().map(|&r| (r, 1.0))),
            ) else {
                panic!("no model through {rows:?}");
            };
            let dot = exact.theta.dot(&eigen.theta);
            assert!((dot.abs() - 1.0).abs() < 1e-9, "{dot}");
            assert!((exact.theta.norm() - 1.0).abs() < 1e-12);
        }
        let four = [row(1.0, 0.0, 1.0, 0.0); 4];
        assert_eq!(
            IronModel::through(&four),
            IronModel::fit(four.iter().map(|&r| (r, 1.0)))
        );
    }

    /// The one-pass truncated cost is the plain one over [`residuals`] to
    /// the bit on every path, with the same sign fix; stopped at a bound,
    /// it returns at least the bound exactly when the plain cost reaches
    /// it. (Every length of a last, partial block.)
    #[test]
    fn truncated_cost_is_the_plain_sum() {
        let all = paper_pairs(3004);
        let mut rng = crate::rng::Rng::new(9);
        for trial in 0..300 {
            let pairs = &all[..all.len() - trial % LANES];
            let scored = Scored::from_pairs(pairs.iter().copied());
            let rows = random_five(pairs, &mut rng);
            let Some(candidate) = IronModel::through(&rows) else {
                continue;
            };
            // Wide thresholds too: every residual then takes its atan2.
            let tau = [0.01, 0.05, 0.3, 1.6][trial % 4];
            let tau2 = tau * tau;
            let mut plain_model = candidate;
            let r = residuals(&mut plain_model, pairs.iter().copied());
            let plain: f64 = r.iter().map(|x| (x * x).min(tau2)).sum();
            for level in Level::available() {
                let mut model = candidate;
                let cost = truncated_cost(level, &mut model, &scored, tau2, f64::INFINITY);
                assert_eq!(cost.to_bits(), plain.to_bits(), "trial {trial}");
                assert_eq!(model, plain_model, "trial {trial}");
                let bound = plain * [0.5, 1.0, 2.0][trial % 3];
                let mut model = candidate;
                let stopped = truncated_cost(level, &mut model, &scored, tau2, bound);
                assert_eq!(stopped >= bound, plain >= bound, "trial {trial}");
                if plain < bound {
                    assert_eq!(stopped.to_bits(), plain.to_bits());
                }
            }
        }
    }

    #[test]
    fn recovers_an_exact_sensor() {
        let errors = crate::sim::SensorErrors {
            bias_x: 0.4,
            bias_y: -0.3,
            sf_x: 1.0,
            sf_y: 1.6,
            declination_deg: 12.0,
        };
        let (mut compass, mut reference) = (vec![], vec![]);
        for k in 0..90 {
            let t = k as f64 * 4.0;
            compass.push(
                errors
                    .compass_of(errors.measure(t, [0.0, 0.0]))
                    .to_radians(),
            );
            reference.push(t.to_radians());
        }
        let w = weights_of(&compass, &reference, 0.01, 1e-9).unwrap();
        assert!(w.iter().all(|&w| w > 0.99), "{w:?}");
    }
}
