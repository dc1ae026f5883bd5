//! Levenberg-Marquardt for weighted, regularised nonlinear least squares.
//!
//! The loss is `sum_i r_i(theta)^2 + sum_j decay_j theta_j^2`, where the
//! residuals `r_i` are already weighted (a row scale of `sqrt(weight) /
//! sigma` makes the data term count squared noise sigmas). The solver asks
//! a problem for two things through [`LeastSquares`], its residuals and
//! the Jacobian of its prediction, as rust-cv's `levenberg-marquardt`
//! crate does; any model that can say those gets the solver. A few dozen
//! parameters and thousands of rows are the textbook case for this method.

use nalgebra::{DMatrix, DVector};

/// A least-squares problem the solver can minimise.
pub(crate) trait LeastSquares {
    /// What evaluating the residuals leaves behind for the Jacobian at the
    /// same parameters (a network's hidden activations, say), so that an
    /// accepted step costs no second evaluation.
    type Cache;

    /// Number of residual rows.
    fn rows(&self) -> usize;

    /// A cache for [`LeastSquares::residuals`] to fill.
    fn cache(&self) -> Self::Cache;

    /// The weighted residuals `r = scale * (target - prediction)` at
    /// `theta` into `r`; returns `sum r^2`.
    fn residuals(&self, theta: &[f64], cache: &mut Self::Cache, r: &mut DVector<f64>) -> f64;

    /// The Jacobian of the weighted prediction, `scale * d prediction / d
    /// theta` (the negative of the residuals'), at the `theta` whose
    /// residuals filled `cache`.
    fn jacobian(&self, theta: &[f64], cache: &Self::Cache, jac: &mut DMatrix<f64>);
}

/// The solver stops when an accepted step lowers the loss by less than this
/// (units: one row's squared normalised residual).
const LOSS_TOLERANCE: f64 = 1e-2;

/// `sum_j decay_j theta_j^2`.
fn penalty(theta: &[f64], decay: &[f64]) -> f64 {
    theta.iter().zip(decay).map(|(t, d)| d * t * t).sum()
}

/// Minimises the loss of `problem` from `theta` in at most
/// `max_iterations` accepted or failed outer steps. Returns the final loss
/// and the iterations taken.
pub(crate) fn levenberg_marquardt<P: LeastSquares>(
    problem: &P,
    theta: &mut [f64],
    decay: &[f64],
    max_iterations: usize,
) -> (f64, usize) {
    let n = problem.rows();
    let np = theta.len();
    let mut jac = DMatrix::<f64>::zeros(n, np);
    let mut r = DVector::<f64>::zeros(n);
    let mut cache = problem.cache();
    let mut r_trial = DVector::<f64>::zeros(n);
    let mut cache_trial = problem.cache();
    let mut loss = problem.residuals(theta, &mut cache, &mut r) + penalty(theta, decay);
    let mut mu = 1e-3;
    let mut nu = 2.0;
    let mut trial = vec![0.0; np];
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        problem.jacobian(theta, &cache, &mut jac);
        // J^T J through the blocked matrix product (matrixmultiply): it is
        // most of the cost of an iteration.
        let jt = jac.transpose();
        let mut normal = &jt * &jac;
        let mut grad = &jt * &r;
        for j in 0..np {
            normal[(j, j)] += decay[j];
            grad[j] -= decay[j] * theta[j];
        }
        // Nielsen's damping update: shrink mu by how well the quadratic model
        // predicted the gain, grow it geometrically on a failed step.
        let mut accepted = None;
        while mu < 1e12 {
            let mut damped = normal.clone();
            for j in 0..np {
                damped[(j, j)] += mu * (normal[(j, j)] + 1e-12);
            }
            let Some(ch) = damped.cholesky() else {
                mu *= nu;
                nu *= 2.0;
                continue;
            };
            let step = ch.solve(&grad);
            let mut predicted = 0.0;
            for j in 0..np {
                trial[j] = theta[j] + step[j];
                predicted += step[j] * (grad[j] + mu * (normal[(j, j)] + 1e-12) * step[j]);
            }
            let trial_loss =
                problem.residuals(&trial, &mut cache_trial, &mut r_trial) + penalty(&trial, decay);
            if trial_loss.is_finite() && trial_loss < loss {
                let rho = (loss - trial_loss) / predicted.max(f64::MIN_POSITIVE);
                mu *= (1.0 / 3.0f64).max(1.0 - (2.0 * rho - 1.0).powi(3));
                mu = mu.max(1e-12);
                nu = 2.0;
                accepted = Some(trial_loss);
                break;
            }
            mu *= nu;
            nu *= 2.0;
        }
        let Some(new_loss) = accepted else { break };
        theta.copy_from_slice(&trial);
        std::mem::swap(&mut cache, &mut cache_trial);
        std::mem::swap(&mut r, &mut r_trial);
        let improvement = loss - new_loss;
        loss = new_loss;
        // The data term is in units of squared noise sigmas: once a step
        // gains less than a hundredth of one, or a ten-thousandth of the
        // loss (far below the loss's own sampling noise of about
        // sqrt(2 n)), the fit has settled.
        if improvement < LOSS_TOLERANCE.max(1e-4 * loss) {
            break;
        }
    }
    (loss, iterations)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `y = a * exp(b x)`, a problem that is not a network, its rows scaled
    /// by `1 / sigma` for a noise scale of 1e-4.
    const SCALE: f64 = 1e4;
    struct Exponential {
        x: Vec<f64>,
        y: Vec<f64>,
    }

    impl LeastSquares for Exponential {
        type Cache = ();
        fn rows(&self) -> usize {
            self.x.len()
        }
        fn cache(&self) {}
        fn residuals(&self, t: &[f64], _: &mut (), r: &mut DVector<f64>) -> f64 {
            let mut sum = 0.0;
            for i in 0..self.x.len() {
                r[i] = SCALE * (self.y[i] - t[0] * (t[1] * self.x[i]).exp());
                sum += r[i] * r[i];
            }
            sum
        }
        fn jacobian(&self, t: &[f64], _: &(), jac: &mut DMatrix<f64>) {
            for i in 0..self.x.len() {
                let e = (t[1] * self.x[i]).exp();
                jac[(i, 0)] = SCALE * e;
                jac[(i, 1)] = SCALE * t[0] * self.x[i] * e;
            }
        }
    }

    #[test]
    fn fits_a_problem_that_is_not_a_network() {
        let x: Vec<f64> = (0..50).map(|i| i as f64 * 0.05).collect();
        let y = x.iter().map(|x| 2.5 * (-1.3 * x).exp()).collect();
        let p = Exponential { x, y };
        let mut theta = [1.0, 0.0];
        let (loss, its) = levenberg_marquardt(&p, &mut theta, &[0.0, 0.0], 200);
        // In squared noise sigmas: settled well inside the noise.
        assert!(loss < 1.0, "loss {loss}");
        assert!(its > 1);
        assert!(
            (theta[0] - 2.5).abs() < 1e-6 && (theta[1] + 1.3).abs() < 1e-6,
            "{theta:?}"
        );
    }
}
