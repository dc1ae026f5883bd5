//! The auxiliary inputs' offsets without a reference heading: fitted with
//! the shape the readings trace, as the tilt terms are
//! ([`ShapeFit::refine_tilt`](super::ShapeFit::refine_tilt)).
//!
//! An input's field `L c a` shifts the ellipse (or ellipsoid) the readings
//! trace by `c a`. Reading by reading the part of the shift along the
//! curve looks like a change of heading; but round the circle the curve's
//! tangent turns, so where the input varies independently of the heading
//! every direction of `c` shows as a distance from the curve at some
//! heading, and the shape alone fixes it:
//! 1. **Start**: an algebraic fit of the quadric with the centre moving
//!    linearly with the inputs (and the tilt terms), `(z - z_0 - sum_k
//!    delta_k a_k)^T A (z - ...) = k`, expanded into terms linear in its
//!    coefficients (the products of the inputs with the readings, and a
//!    polynomial of the inputs).
//! 2. **Separable**: an input that the heading (of the start's shape)
//!    explains is not fitted ([`super::aux`]'s check).
//! 3. **Refinement**: Levenberg-Marquardt on `|W (x - c - K t - sum_k a_k
//!    L(t) c_k)| = 1` (`x` the levelled field in 2-D, the reading in 3-D;
//!    `L(t)` the levelling, or the identity in 3-D, where the dip's
//!    condition `vertical(W d) = n_z` joins it as in the shape's own joint
//!    refinement), Tukey-reweighted on the distance from the shape until
//!    the weights settle. The vertical part of an offset reaches the
//!    levelled field only through the tilt: it is fitted only where the
//!    tilt varies, as with a reference.
//!
//! The compensated readings then go through the reference-free training
//! as any others.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::aux::{separable, start, AuxFit, AuxOffsets};
use super::{tilt_terms, ShapeFit, Variant};
use crate::heading::Tilt;
use crate::report::AuxState;
use crate::robust::{mad_sigma, tukey_weight, TUKEY_C};
use crate::samples::FieldReading;

/// Readings per coefficient of the joint shape the fit takes at least.
const READINGS_PER_COEFFICIENT: usize = 4;
/// Tukey reweighting rounds.
const ROUNDS: usize = 8;
/// Levenberg-Marquardt steps per round.
const STEPS: usize = 30;
/// Residual floor of the reweighting (relative field).
const SIGMA_FLOOR: f64 = 1e-9;

/// The offsets of the inputs of `readings` (no reference heading) that
/// vary independently of the heading, fitted with the shape in `variant`;
/// the others kept from `prior`, or zero. An input that varies but cannot
/// be fitted here (too few readings, no shape) is reported
/// [`AuxState::NeedsReference`] (or [`AuxState::Kept`] with a prior).
pub(crate) fn unreferenced(
    readings: &[FieldReading],
    n: usize,
    variant: Variant,
    prior: Option<&AuxOffsets>,
) -> AuxFit {
    let (mut fit, varying) = start(readings, n, prior);
    let had_prior = prior.is_some_and(|p| p.count() == n);
    let refuse = |fit: &mut AuxFit, k: usize| {
        fit.states[k] = if had_prior {
            AuxState::Kept
        } else {
            AuxState::NeedsReference
        };
    };
    if varying.is_empty() {
        return fit;
    }
    let problem = Problem::new(readings, variant, &varying, &fit.offsets, n);
    let needed = READINGS_PER_COEFFICIENT * problem.algebraic_terms();
    let Some(initial) = (readings.len() >= needed)
        .then(|| problem.algebraic())
        .flatten()
    else {
        for &k in &varying {
            refuse(&mut fit, k);
        }
        return fit;
    };
    // Separable from the heading of the start's shape and from that of the
    // shape without the inputs (any rotation of either spans the same
    // cosine and sine): an input that follows the heading deforms the
    // shape it is fitted with, so the start's heading alone would not
    // show it.
    let psi: Vec<f64> = (0..readings.len())
        .map(|i| {
            let v = problem.unit(&initial, i);
            v[1].atan2(v[0])
        })
        .collect();
    let rows = readings.iter().map(|r| (r, 1.0));
    let plain = match variant {
        Variant::Levelled { .. } => ShapeFit::ellipse(rows),
        Variant::Body => ShapeFit::ellipsoid(rows),
    };
    let psi_plain: Option<Vec<f64>> = plain.map(|shape| {
        readings
            .iter()
            .map(|r| {
                let v = shape.unit(r);
                v[1].atan2(v[0])
            })
            .collect()
    });
    let mut fitted = Vec::new();
    for (i, &k) in varying.iter().enumerate() {
        if separable(readings, &psi, k)
            && psi_plain.as_ref().is_none_or(|p| separable(readings, p, k))
        {
            fitted.push(i);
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
    let problem = if fitted.len() == varying.len() {
        problem
    } else {
        let inputs: Vec<usize> = fitted.iter().map(|&i| varying[i]).collect();
        Problem::new(readings, variant, &inputs, &fit.offsets, n)
    };
    let Some(mut params) = problem.algebraic() else {
        for &i in &fitted {
            refuse(&mut fit, varying[i]);
        }
        return fit;
    };
    let mut weights = vec![1.0; readings.len()];
    for _ in 0..ROUNDS {
        problem.refine(&mut params, &weights);
        let residuals: Vec<f64> = (0..readings.len())
            .map(|i| problem.residual(&params, i))
            .collect();
        let sigma = mad_sigma(&residuals, SIGMA_FLOOR);
        let next: Vec<f64> = residuals
            .iter()
            .map(|&r| tukey_weight(r, TUKEY_C * sigma))
            .collect();
        if next == weights {
            break;
        }
        weights = next;
    }
    let offsets = problem.offsets(&params);
    if !offsets.iter().flatten().all(|x| x.is_finite()) {
        for &i in &fitted {
            refuse(&mut fit, varying[i]);
        }
        return fit;
    }
    for (&k, c) in problem.inputs.iter().zip(offsets) {
        fit.offsets.per_unit[k] = c;
        fit.states[k] = AuxState::Fitted;
    }
    fit
}

/// The joint shape of one window: per reading the point `x` (levelled
/// field or reading, the inputs not fitted compensated), its tilt terms,
/// the levelling of a body-frame offset and the fitted inputs.
struct Problem {
    /// 2 (levelled) or 3 (body frame).
    dim: usize,
    /// The tilt columns fitted (2-D only).
    tilt: Vec<usize>,
    /// Components of each offset fitted: 3, or 2 where the vertical part
    /// is not observable.
    per_input: usize,
    /// The inputs fitted (their indices among the reading's inputs).
    inputs: Vec<usize>,
    points: Vec<[f64; 3]>,
    terms: Vec<[f64; 2]>,
    /// The levelling's rows for a body-frame offset (2-D), 2x3 row-major.
    levelling: Vec<[f64; 6]>,
    /// The body-frame direction of gravity (3-D only: the dip condition).
    down: Vec<[f64; 3]>,
    aux: Vec<Vec<f64>>,
}

/// The parameters: `W` (dim x dim, row-major), the centre, `K` (dim x
/// tilt columns), then per input its offset's fitted components.
type Params = DVector<f64>;

impl Problem {
    fn new(
        readings: &[FieldReading],
        variant: Variant,
        inputs: &[usize],
        fixed: &AuxOffsets,
        n: usize,
    ) -> Problem {
        let (dim, tilt) = match variant {
            Variant::Levelled { tilt } => (2, (0..2).filter(|&j| tilt[j]).collect::<Vec<_>>()),
            Variant::Body => (3, Vec::new()),
        };
        let per_input = if dim == 3 || !tilt.is_empty() { 3 } else { 2 };
        let not_fitted: Vec<usize> = (0..n).filter(|k| !inputs.contains(k)).collect();
        let mut problem = Problem {
            dim,
            tilt,
            per_input,
            inputs: inputs.to_vec(),
            points: Vec::with_capacity(readings.len()),
            terms: Vec::with_capacity(readings.len()),
            levelling: Vec::with_capacity(readings.len()),
            down: Vec::with_capacity(readings.len()),
            aux: Vec::with_capacity(readings.len()),
        };
        for r in readings {
            let mut m = r.mag;
            for &k in &not_fitted {
                for j in 0..3 {
                    m[j] -= fixed.per_unit[k][j] * r.aux[k];
                }
            }
            let t = Tilt::new(r.roll_deg, r.pitch_deg);
            let l = t.level(m);
            problem
                .points
                .push(if dim == 2 { [l.x, l.y, 0.0] } else { m });
            problem.terms.push(tilt_terms(r.roll_deg, r.pitch_deg));
            let e = [
                t.level([1.0, 0.0, 0.0]),
                t.level([0.0, 1.0, 0.0]),
                t.level([0.0, 0.0, 1.0]),
            ];
            problem
                .levelling
                .push([e[0].x, e[1].x, e[2].x, e[0].y, e[1].y, e[2].y]);
            problem.down.push([
                -t.sin_pitch,
                t.cos_pitch * t.sin_roll,
                t.cos_pitch * t.cos_roll,
            ]);
            problem.aux.push(inputs.iter().map(|&k| r.aux[k]).collect());
        }
        problem
    }

    /// The shifts the algebraic start moves the centre with: the inputs,
    /// then the tilt columns.
    fn shifts(&self, i: usize) -> Vec<f64> {
        let mut s = self.aux[i].clone();
        s.extend(self.tilt.iter().map(|&l| self.terms[i][l]));
        s
    }

    /// Coefficients of the algebraic start.
    fn algebraic_terms(&self) -> usize {
        let d = self.dim;
        let s = self.inputs.len() + self.tilt.len();
        d * (d + 1) / 2 + d + d * s + s + s * (s + 1) / 2
    }

    /// `W`, the centre, `K`, the offsets, and in 3-D the calibrated
    /// field's vertical component (the sine of the dip).
    fn param_count(&self) -> usize {
        self.dim * self.dim
            + self.dim
            + self.dim * self.tilt.len()
            + self.per_input * self.inputs.len()
            + usize::from(self.dim == 3)
    }

    /// The algebraic start (see the module's documentation), on the points
    /// and shifts centred and scaled; `None` when it fixes no ellipse or
    /// ellipsoid.
    fn algebraic(&self) -> Option<Params> {
        let (d, count) = (self.dim, self.points.len());
        let s = self.inputs.len() + self.tilt.len();
        let nf = count as f64;
        let mut mean = [0.0; 3];
        for p in &self.points {
            for j in 0..d {
                mean[j] += p[j] / nf;
            }
        }
        let scale = (self
            .points
            .iter()
            .map(|p| (0..d).map(|j| (p[j] - mean[j]).powi(2)).sum::<f64>())
            .sum::<f64>()
            / nf)
            .sqrt();
        let shifts: Vec<Vec<f64>> = (0..count).map(|i| self.shifts(i)).collect();
        let mut s_mean = vec![0.0; s];
        let mut s_sd = vec![0.0; s];
        for k in 0..s {
            s_mean[k] = shifts.iter().map(|x| x[k]).sum::<f64>() / nf;
            s_sd[k] = (shifts
                .iter()
                .map(|x| (x[k] - s_mean[k]).powi(2))
                .sum::<f64>()
                / nf)
                .sqrt();
        }
        if !(scale > 0.0 && scale.is_finite() && s_sd.iter().all(|&v| v > 0.0)) {
            return None;
        }
        let terms = self.algebraic_terms();
        let mut ata = DMatrix::<f64>::zeros(terms, terms);
        let mut atb = DVector::<f64>::zeros(terms);
        let mut row = DVector::<f64>::zeros(terms);
        for (p, sh) in self.points.iter().zip(&shifts) {
            let z: Vec<f64> = (0..d).map(|j| (p[j] - mean[j]) / scale).collect();
            let alpha: Vec<f64> = (0..s).map(|k| (sh[k] - s_mean[k]) / s_sd[k]).collect();
            let mut o = 0;
            for a in 0..d {
                for b in a..d {
                    row[o] = if a == b {
                        z[a] * z[a]
                    } else {
                        2.0 * z[a] * z[b]
                    };
                    o += 1;
                }
            }
            for a in 0..d {
                row[o] = z[a];
                o += 1;
            }
            for al in &alpha {
                for a in 0..d {
                    row[o] = z[a] * al;
                    o += 1;
                }
            }
            for k in 0..s {
                row[o] = alpha[k];
                o += 1;
                for l in k..s {
                    row[o] = alpha[k] * alpha[l];
                    o += 1;
                }
            }
            ata.syger(1.0, &row, &row, 1.0);
            atb.axpy(1.0, &row, 1.0);
        }
        let ridge = ata.trace().max(f64::MIN_POSITIVE) / terms as f64;
        for k in 0..terms {
            ata[(k, k)] += 1e-12 * ridge;
        }
        let t = ata.cholesky()?.solve(&atb);
        let mut a = DMatrix::<f64>::zeros(d, d);
        let mut o = 0;
        for i in 0..d {
            for j in i..d {
                a[(i, j)] = t[o];
                a[(j, i)] = t[o];
                o += 1;
            }
        }
        let g = DVector::from_iterator(d, (0..d).map(|j| t[o + j]));
        o += d;
        let a_inv = a.clone().try_inverse()?;
        // z^T A z - 2 z^T A z_0 - 2 sum_k alpha_k z^T A delta_k + ...: the
        // linear coefficients are -2 A z_0 and -2 A delta_k.
        let z0 = -(&a_inv * &g) / 2.0;
        let mut delta = Vec::with_capacity(s);
        for _ in 0..s {
            let h = DVector::from_iterator(d, (0..d).map(|j| t[o + j]));
            o += d;
            delta.push(-(&a_inv * h) / 2.0);
        }
        let k = 1.0 + (z0.transpose() * &a * &z0)[0];
        let root = sqrt_positive(&(a / k))?;
        let w = root / scale;
        // In the points' units: the shift per unit of each, and the centre
        // where every shift is zero.
        let per_unit: Vec<Vec<f64>> = (0..s)
            .map(|k| (0..d).map(|j| delta[k][j] * scale / s_sd[k]).collect())
            .collect();
        let mut centre: Vec<f64> = (0..d).map(|j| mean[j] + z0[j] * scale).collect();
        for k in 0..s {
            for j in 0..d {
                centre[j] -= per_unit[k][j] * s_mean[k];
            }
        }
        let mut params = DVector::<f64>::zeros(self.param_count());
        for i in 0..d * d {
            params[i] = w[(i / d, i % d)];
        }
        let mut o = d * d;
        for j in 0..d {
            params[o + j] = centre[j];
        }
        o += d;
        let ni = self.inputs.len();
        for j in 0..d {
            for (c, _) in self.tilt.iter().enumerate() {
                params[o + j * self.tilt.len() + c] = per_unit[ni + c][j];
            }
        }
        o += d * self.tilt.len();
        for (k, shift) in per_unit.iter().take(ni).enumerate() {
            for j in 0..d.min(self.per_input) {
                params[o + self.per_input * k + j] = shift[j];
            }
        }
        if d == 3 {
            // The vertical component the start's shape gives on average.
            let last = params.len() - 1;
            params[last] = (0..count)
                .map(|i| {
                    let v = self.unit(&params, i);
                    let g = self.down[i];
                    g[0] * v[0] + g[1] * v[1] + g[2] * v[2]
                })
                .sum::<f64>()
                / nf;
        }
        params.iter().all(|x| x.is_finite()).then_some(params)
    }

    /// The offset of each fitted input, body frame (the vertical 0 where
    /// not fitted).
    fn offsets(&self, p: &Params) -> Vec<[f64; 3]> {
        let o = self.dim * self.dim + self.dim + self.dim * self.tilt.len();
        (0..self.inputs.len())
            .map(|k| {
                let b = o + self.per_input * k;
                [
                    p[b],
                    p[b + 1],
                    if self.per_input == 3 { p[b + 2] } else { 0.0 },
                ]
            })
            .collect()
    }

    /// Reading `i`'s point less the centre, the tilt terms and the inputs'
    /// field: `d = x - c - K t - sum_k a_k L c_k`.
    fn difference(&self, p: &Params, i: usize) -> [f64; 3] {
        let d = self.dim;
        let x = self.points[i];
        let nt = self.tilt.len();
        let mut out = [0.0; 3];
        let o = d * d + d + d * nt;
        for j in 0..d {
            out[j] = x[j] - p[d * d + j];
            for (c, &l) in self.tilt.iter().enumerate() {
                out[j] -= p[d * d + d + j * nt + c] * self.terms[i][l];
            }
        }
        for (k, a) in self.aux[i].iter().enumerate() {
            let b = o + self.per_input * k;
            let c = [
                p[b],
                p[b + 1],
                if self.per_input == 3 { p[b + 2] } else { 0.0 },
            ];
            let shift = self.shift(i, &c);
            for j in 0..d {
                out[j] -= shift[j] * a;
            }
        }
        out
    }

    /// A body-frame offset in reading `i`'s point frame.
    fn shift(&self, i: usize, c: &[f64; 3]) -> [f64; 3] {
        if self.dim == 3 {
            return *c;
        }
        let l = &self.levelling[i];
        [
            l[0] * c[0] + l[1] * c[1] + l[2] * c[2],
            l[3] * c[0] + l[4] * c[1] + l[5] * c[2],
            0.0,
        ]
    }

    /// `W d`, the reading on the unit circle or sphere.
    fn unit(&self, p: &Params, i: usize) -> [f64; 3] {
        let d = self.dim;
        let diff = self.difference(p, i);
        let mut v = [0.0; 3];
        for j in 0..d {
            for l in 0..d {
                v[j] += p[j * d + l] * diff[l];
            }
        }
        v
    }

    /// `|W d| - 1`, relative to the field.
    fn residual(&self, p: &Params, i: usize) -> f64 {
        let v = self.unit(p, i);
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - 1.0
    }

    /// In 3-D, `vertical(W d) - n_z`: the dip is the same at every
    /// attitude (the second condition of the shape's joint refinement),
    /// which pins the directions a band of the sphere leaves loose.
    fn dip_residual(&self, p: &Params, i: usize) -> f64 {
        let v = self.unit(p, i);
        let g = self.down[i];
        g[0] * v[0] + g[1] * v[1] + g[2] * v[2] - p[p.len() - 1]
    }

    fn cost(&self, p: &Params, weights: &[f64]) -> f64 {
        weights
            .iter()
            .enumerate()
            .filter(|(_, &w)| w > 0.0)
            .map(|(i, &w)| {
                let dip = if self.dim == 3 {
                    self.dip_residual(p, i).powi(2)
                } else {
                    0.0
                };
                w * (self.residual(p, i).powi(2) + dip)
            })
            .sum()
    }

    /// Levenberg-Marquardt on the weighted residuals; keeps `p` where a
    /// step fails.
    fn refine(&self, p: &mut Params, weights: &[f64]) {
        let (d, np, nt) = (self.dim, self.param_count(), self.tilt.len());
        let mut current = self.cost(p, weights);
        let mut lambda = 1e-6;
        let mut normal = DMatrix::<f64>::zeros(np, np);
        let mut rhs = DVector::<f64>::zeros(np);
        let mut a = DVector::<f64>::zeros(np);
        for _ in 0..STEPS {
            normal.fill(0.0);
            rhs.fill(0.0);
            for (i, &weight) in weights.iter().enumerate() {
                if weight <= 0.0 {
                    continue;
                }
                let diff = self.difference(p, i);
                let v = self.unit(p, i);
                let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                    .sqrt()
                    .max(f64::MIN_POSITIVE);
                let u: Vec<f64> = (0..d).map(|j| v[j] / norm).collect();
                let mut conditions = vec![(u, norm - 1.0, 0.0)];
                if d == 3 {
                    conditions.push((self.down[i].to_vec(), self.dip_residual(p, i), -1.0));
                }
                for (dir, residual, dn) in conditions {
                    // W^T dir: how the residual moves against a shift of d.
                    let wu: Vec<f64> = (0..d)
                        .map(|l| (0..d).map(|j| p[j * d + l] * dir[j]).sum())
                        .collect();
                    a.fill(0.0);
                    for j in 0..d {
                        for l in 0..d {
                            a[j * d + l] = dir[j] * diff[l];
                        }
                        a[d * d + j] = -wu[j];
                        for (c, &l) in self.tilt.iter().enumerate() {
                            a[d * d + d + j * nt + c] = -wu[j] * self.terms[i][l];
                        }
                    }
                    let o = d * d + d + d * nt;
                    for (k, &ak) in self.aux[i].iter().enumerate() {
                        for j in 0..self.per_input {
                            let mut e = [0.0; 3];
                            e[j] = 1.0;
                            let shift = self.shift(i, &e);
                            a[o + self.per_input * k + j] =
                                -ak * (0..d).map(|l| wu[l] * shift[l]).sum::<f64>();
                        }
                    }
                    if d == 3 {
                        a[np - 1] = dn;
                    }
                    normal.syger(weight, &a, &a, 1.0);
                    rhs.axpy(-weight * residual, &a, 1.0);
                }
            }
            let mut improved = false;
            while lambda < 1e6 {
                let mut damped = normal.clone();
                for k in 0..np {
                    damped[(k, k)] += lambda * (normal[(k, k)] + 1e-12);
                }
                let Some(step) = damped.cholesky().map(|c| c.solve(&rhs)) else {
                    lambda *= 10.0;
                    continue;
                };
                let next = &*p + step;
                let c = self.cost(&next, weights);
                if c.is_finite() && c <= current {
                    improved = c < current * (1.0 - 1e-12);
                    *p = next;
                    current = c;
                    lambda = (lambda / 10.0).max(1e-9);
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
    }
}

/// The symmetric square root of a symmetric positive definite matrix;
/// `None` when it is not positive definite (no ellipse or ellipsoid).
fn sqrt_positive(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let eig = SymmetricEigen::new(m.clone());
    let largest = eig.eigenvalues.max();
    if !(largest.is_finite() && eig.eigenvalues.min() > 1e-9 * largest) {
        return None;
    }
    let roots = eig.eigenvalues.map(f64::sqrt);
    Some(&eig.eigenvectors * DMatrix::from_diagonal(&roots) * eig.eigenvectors.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::heading::level;
    use crate::sim::{vehicle_draw, VehicleConfig};

    /// Noise-free readings of `cfg` with a field of `c` per unit of an
    /// input that does not follow the heading (or, `bound`, that does).
    fn readings(cfg: VehicleConfig, c: [f64; 3], bound: bool) -> Vec<FieldReading> {
        let cfg = VehicleConfig {
            noise_sd: 0.0,
            reference_noise_deg: 0.0,
            tilt_noise_deg: 0.0,
            ..cfg
        };
        vehicle_draw(&cfg, 7)
            .training
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let i = i as f64;
                let a = if bound {
                    10.0 * x.true_deg.to_radians().cos()
                } else {
                    10.0 + 8.0 * (i * 0.37).sin() + 5.0 * (i * 0.011).cos()
                };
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
            .collect()
    }

    fn variant(r: &[FieldReading]) -> Variant {
        let t: Vec<[f64; 2]> = r
            .iter()
            .map(|r| tilt_terms(r.roll_deg, r.pitch_deg))
            .collect();
        Variant::for_tilt(&t)
    }

    #[test]
    fn the_shape_alone_recovers_the_offset_per_unit_in_every_form() {
        let c = [0.03, -0.02, 0.05];
        // Exact where the model is (level, 3-D); the levelled form's tilt
        // terms are exact to first order in the tilt only.
        for (cfg, tol, tol_z) in [
            (VehicleConfig::car(0.0, 0.0), 1e-9, None),
            (VehicleConfig::car(3.0, 0.0), 1e-4, Some(5e-3)),
            (VehicleConfig::boat(0.0), 1e-9, Some(1e-9)),
        ] {
            let r = readings(cfg, c, false);
            let v = variant(&r);
            let got = unreferenced(&r, 1, v, None);
            assert_eq!(got.states, [AuxState::Fitted], "{v:?}");
            let g = got.offsets.per_unit[0];
            assert!(
                (g[0] - c[0]).abs() < tol && (g[1] - c[1]).abs() < tol,
                "{v:?} {g:?}"
            );
            match tol_z {
                Some(tol_z) => assert!((g[2] - c[2]).abs() < tol_z, "{v:?} {g:?}"),
                None => assert_eq!(g[2], 0.0),
            }
        }
    }

    #[test]
    fn an_input_that_follows_the_heading_or_never_varies_is_not_fitted() {
        let c = [0.03, -0.02, 0.05];
        let r = readings(VehicleConfig::car(0.0, 0.0), c, true);
        let got = unreferenced(&r, 1, variant(&r), None);
        assert_eq!(got.states, [AuxState::NotSeparable]);
        assert_eq!(got.offsets.per_unit[0], [0.0; 3]);
        let mut r = readings(VehicleConfig::car(0.0, 0.0), [0.0; 3], false);
        for x in &mut r {
            x.aux[0] = 3.0;
        }
        let got = unreferenced(&r, 1, variant(&r), None);
        assert_eq!(got.states, [AuxState::Constant]);
        // Too few readings for the joint shape: needs a reference.
        let r = readings(VehicleConfig::car(0.0, 0.0), c, false);
        let got = unreferenced(&r[..20], 1, variant(&r[..20]), None);
        assert_eq!(got.states, [AuxState::NeedsReference]);
    }
}
