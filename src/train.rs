//! Training: from samples to a [`Correction`], robustly.
//!
//! For every model kind:
//!
//! 1. a consensus of the physical deviation model (`iron`: hard and soft
//!    iron, five parameters) marks the disturbed samples, even where they
//!    outnumber the clean ones locally;
//! 2. from its weights, a stiff robust harmonic pre-fit (4th order) settles
//!    the weights and the noise scale before the model sees any data, so no
//!    restart starts from a fit dragged by the disturbances;
//! 3. the model is fitted by weighted least squares: Levenberg-Marquardt
//!    with weight decay for the networks (several seeded restarts, screened
//!    by short runs on a strided subset, the best run to convergence),
//!    linear least squares for the harmonic series;
//! 4. Tukey reweighting on the model's own residuals, warm-started, until
//!    the weights settle (iteratively reweighted least squares), the noise
//!    scale taken over the kept samples; then runs of consecutive samples
//!    offset alike are rejected too (`runs`) and the weights settle again;
//! 5. cross-validation over heading sectors estimates the out-of-sample
//!    error: each fold leaves out every fifth 10-degree sector of reference
//!    heading and is refitted from the final model with the final weights.
//!
//! Everything is sequential and seeded: the same data in the same order and
//! the same settings give a bit-identical model on the same machine.

use crate::angle::wrap_pi;
use crate::config::ModelKind;
use crate::harmonic::{self, Harmonic, Robustness};
use crate::iron;
use crate::lm::{self, Problem};
use crate::model::Correction;
use crate::network::{Network, ScalarNetwork};
use crate::rng::Rng;
use crate::robust::{mad_sigma, reweight};
use crate::runs::flag_runs;

/// Training samples in the models' own units.
#[derive(Debug, Clone, Default)]
pub struct TrainData {
    /// Compass heading, radians.
    pub compass_rad: Vec<f64>,
    /// Correction `reference - compass - offset`, radians in `[-pi, pi)`.
    pub correction: Vec<f64>,
    /// Reference heading in turns, `[0, 1)` (the paper network's target).
    pub reference_turns: Vec<f64>,
    /// 10-degree sector of each sample's reference heading, `0..36`; the
    /// cross-validation fold is `sector % CV_FOLDS`.
    pub sector: Vec<usize>,
}

impl TrainData {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.compass_rad.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.compass_rad.is_empty()
    }
}

/// What the trainer needs to know from the configuration.
#[derive(Debug, Clone)]
pub struct TrainSettings {
    /// The model to train.
    pub model: ModelKind,
    /// Hidden neurons of the networks.
    pub hidden: usize,
    /// Order of the harmonic model.
    pub harmonic_order: usize,
    /// Seeded restarts (at least 1).
    pub restarts: usize,
    /// Levenberg-Marquardt iterations per restart and per reweighting round.
    pub max_iterations: usize,
    /// Weight decay, in units of one sample's normalised squared residual.
    pub weight_decay: f64,
    /// Robust (Tukey) loss; false gives plain least squares.
    pub robust: bool,
    /// Seed of the restarts.
    pub seed: u64,
    /// The offset the corrections were centred on, degrees.
    pub offset_deg: f64,
}

/// A trained model and what training learned about the samples.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// The model.
    pub correction: Correction,
    /// Final weight of each sample in `[0, 1]`; 0 marks a rejected sample.
    pub weights: Vec<f64>,
    /// Robust noise scale of the residuals, radians.
    pub sigma: f64,
    /// Optimiser iterations (LM steps or least-squares solves), all together.
    pub iterations: usize,
    /// Cross-validated RMS error over the kept samples, degrees.
    pub cv_rms_deg: f64,
}

/// Number of cross-validation folds.
pub const CV_FOLDS: usize = 5;

/// Smallest noise scale the robust weights assume (radians, ~0.06 deg, finer
/// than magnetic compasses resolve): on noise-free data the Tukey cut would
/// otherwise reject the model's own small misfit as disturbances.
const SIGMA_FLOOR: f64 = 1e-3;
/// Order of the robust harmonic pre-fit. It is stiff on purpose: a 6th
/// order follows disturbed stretches where they outnumber the clean samples
/// locally. Over 100 draws of the paper's protocol at 40 % disturbed data, 4
/// against 6 gives the network 0.47 against 0.60 degrees noise-free (worst
/// draw 1.2 against 3.5), for a loss of 0.002 at 6.25 %.
const PREFIT_ORDER: usize = 4;
/// Iterations each restart gets before the best one is run to convergence.
const SCREEN_ITERATIONS: usize = 15;
/// Tukey's constant for the reweighting rounds, in noise sigmas. The
/// textbook 4.685 (95 % efficiency on pure Gaussian noise) keeps the small
/// disturbances, which offset a stretch of headings by two to four sigmas
/// and bend the fit; 3.0 rejects them. On the paper's protocol it cuts the
/// network's noise-free error at 25 % disturbed data from 0.52 to 0.36
/// degrees for a loss of 0.006 at 6.25 % (`examples/paper_tables`).
const REJECT_C: f64 = 3.0;
/// Most samples a fit sees (see [`Problem::strided`]).
const FIT_SAMPLES: usize = 50_000;
/// Most samples the restarts see.
const RESTART_SAMPLES: usize = 2000;
/// Tukey reweighting rounds after the restarts.
const REWEIGHT_ROUNDS: usize = 4;
/// Scans for disturbed runs after the reweighting settles.
const RUN_SCANS: usize = 3;
/// Levenberg-Marquardt iterations of a cross-validation refit: it starts
/// from the final model, a few steps from the fold's own optimum.
const CV_ITERATIONS: usize = 10;
/// Most samples a cross-validation refit sees.
const CV_SAMPLES: usize = 4000;

/// Trains the configured model on `data`. Errors carry a human-readable reason.
pub fn fit(data: &TrainData, s: &TrainSettings) -> Result<TrainOutcome, String> {
    let n = data.len();
    let (sin, cos): (Vec<f64>, Vec<f64>) = data.compass_rad.iter().map(|x| x.sin_cos()).unzip();
    let order = PREFIT_ORDER.min(n.saturating_sub(1) / 4).max(1);
    // The physical model's consensus finds the disturbed samples first;
    // the harmonic fits start from its weights.
    let start_weights = if s.robust {
        let reference: Vec<f64> = data
            .reference_turns
            .iter()
            .map(|t| t * std::f64::consts::TAU)
            .collect();
        let spread = harmonic::local_spread(&cos, &sin, &data.correction, SIGMA_FLOOR);
        iron::consensus_weights(&data.compass_rad, &reference, spread, SIGMA_FLOOR)
    } else {
        None
    };
    let balance = coverage_balance(&data.sector);
    let robustness = Robustness {
        tukey_c: REJECT_C,
        sigma_floor: SIGMA_FLOOR,
        start: start_weights.as_deref(),
        balance: Some(&balance),
    };
    let prefit = harmonic::fit_robust(&cos, &sin, &data.correction, order, &robustness)
        .ok_or("the harmonic pre-fit is singular (too few distinct headings)")?;
    let start = Start {
        weights: if s.robust {
            prefit.weights
        } else {
            vec![1.0; n]
        },
        sigma: prefit.sigma,
        iterations: prefit.rounds,
    };
    let outcome = match s.model {
        ModelKind::Network => {
            let features = Features {
                inputs: 2,
                f1: &cos,
                f2: &sin,
                target: &data.correction,
                wrap: wrap_pi,
                unit_deg: 1f64.to_degrees(),
                balance: &balance,
            };
            let fitted = fit_mlp(&features, start, s, periodic_start)?;
            let cv = cross_validate_mlp(&features, &fitted, s, &data.sector);
            let network = Network::from_params(s.hidden, &fitted.theta);
            fitted.into_outcome(
                Correction::Network {
                    offset_deg: s.offset_deg,
                    network,
                },
                cv,
            )
        }
        ModelKind::PaperNetwork => {
            let x: Vec<f64> = data
                .compass_rad
                .iter()
                .map(|r| r / std::f64::consts::TAU)
                .collect();
            let x: Vec<f64> = x.iter().map(|t| t.rem_euclid(1.0)).collect();
            let features = Features {
                inputs: 1,
                f1: &x,
                f2: &x,
                target: &data.reference_turns,
                wrap: |t| t - t.round(),
                unit_deg: 360.0,
                balance: &balance,
            };
            // The paper's targets are headings, not corrections: their noise
            // scale in turns is the pre-fit's in radians over 2 pi.
            let start = Start {
                sigma: start.sigma / std::f64::consts::TAU,
                ..start
            };
            let fitted = fit_mlp(&features, start, s, scalar_start)?;
            let cv = cross_validate_mlp(&features, &fitted, s, &data.sector);
            let network = ScalarNetwork::from_params(s.hidden, &fitted.theta);
            fitted.into_outcome(Correction::PaperNetwork { network }, cv)
        }
        ModelKind::Harmonic => fit_harmonic(&cos, &sin, data, start, &robustness, s)?,
    };
    outcome
        .correction
        .validate()
        .map_err(|e| format!("the fit produced an unusable model: {e}"))?;
    Ok(outcome)
}

/// Sample weights and noise scale a fit starts from.
#[derive(Debug, Clone)]
struct Start {
    weights: Vec<f64>,
    sigma: f64,
    iterations: usize,
}

/// A network's inputs and targets, and how its residuals wrap.
struct Features<'a> {
    inputs: usize,
    f1: &'a [f64],
    f2: &'a [f64],
    target: &'a [f64],
    /// Wraps a residual in target units onto the circle.
    wrap: fn(f64) -> f64,
    /// Degrees per target unit.
    unit_deg: f64,
    /// Fixed factor on each sample's least-squares weight
    /// ([`coverage_balance`]).
    balance: &'a [f64],
}

impl Features<'_> {
    fn problem(&self, weights: &[f64], sigma: f64, keep: impl Fn(usize) -> bool) -> Problem {
        Problem::new(
            self.inputs,
            (self.f1, self.f2),
            self.target,
            &harmonic::balanced(weights, Some(self.balance)),
            sigma,
            keep,
        )
    }

    fn residual(&self, theta: &[f64], hidden: usize, i: usize) -> f64 {
        (self.wrap)(
            self.target[i] - lm::predict(theta, self.inputs, hidden, self.f1[i], self.f2[i]),
        )
    }
}

/// A fitted network's flat weights and the state of its samples.
struct FittedMlp {
    theta: Vec<f64>,
    weights: Vec<f64>,
    sigma: f64,
    iterations: usize,
}

impl FittedMlp {
    fn into_outcome(self, correction: Correction, cv_rms_deg: f64) -> TrainOutcome {
        TrainOutcome {
            correction,
            weights: self.weights,
            sigma: self.sigma,
            iterations: self.iterations,
            cv_rms_deg,
        }
    }
}

/// Per-weight decay: every weight but the output bias (the last one).
fn decay_vector(count: usize, weight_decay: f64) -> Vec<f64> {
    let mut d = vec![weight_decay; count];
    d[count - 1] = 0.0;
    d
}

/// Restarts, refinement and Tukey reweighting of a network.
fn fit_mlp(
    f: &Features,
    start: Start,
    s: &TrainSettings,
    initial: fn(usize, usize, &mut Rng) -> Vec<f64>,
) -> Result<FittedMlp, String> {
    let n = f.target.len();
    let h = s.hidden;
    let Start {
        mut weights,
        mut sigma,
        mut iterations,
    } = start;
    let decay = decay_vector(lm::param_count(f.inputs, h), s.weight_decay);
    let mut rng = Rng::new(s.seed);
    // Beyond FIT_SAMPLES an evenly strided subset carries the fit: 49
    // weights gain nothing measurable from more, and the Jacobian of ten
    // million samples would need gigabytes. Robust weights are still set for
    // every sample.
    let active = f.problem(&weights, sigma, |_| true).strided(FIT_SAMPLES);
    // Restarts run on a smaller subset still, so their cost does not grow
    // with the data; the winner is then refined on the larger one.
    let subset = active.strided(RESTART_SAMPLES);
    // With several restarts each is screened by a short run and only the
    // best is run to convergence.
    let screen = if s.restarts > 1 {
        SCREEN_ITERATIONS.min(s.max_iterations)
    } else {
        s.max_iterations
    };
    let mut best: Option<(Vec<f64>, f64)> = None;
    for restart in 0..s.restarts.max(1) {
        let mut theta = initial(h, restart, &mut rng);
        lm::fit_output_layer(&mut theta, h, &subset, s.weight_decay);
        let (loss, its) = lm::levenberg_marquardt(&mut theta, h, &subset, &decay, screen);
        iterations += its;
        if loss.is_finite() && best.as_ref().is_none_or(|(_, b)| loss < *b) {
            best = Some((theta, loss));
        }
    }
    let (mut theta, _) = best.ok_or("no restart reached a finite loss")?;
    if screen < s.max_iterations {
        iterations += lm::levenberg_marquardt(&mut theta, h, &subset, &decay, s.max_iterations).1;
    }
    if subset.len() < active.len() {
        iterations += lm::levenberg_marquardt(&mut theta, h, &active, &decay, s.max_iterations).1;
    }

    if s.robust {
        // Reweighting until the weights settle; then runs of samples offset
        // alike are rejected too (`runs`) and the weights settle again.
        let mut residuals = vec![0.0; n];
        let mut in_runs = vec![false; n];
        let sigma_floor = SIGMA_FLOOR.to_degrees() / f.unit_deg;
        for scan in 0..=RUN_SCANS {
            for _ in 0..REWEIGHT_ROUNDS {
                for (i, r) in residuals.iter_mut().enumerate() {
                    *r = f.residual(&theta, h, i);
                }
                let (s_new, change) =
                    reweight(&residuals, &mut weights, &in_runs, REJECT_C, sigma_floor);
                sigma = s_new;
                if change < 1e-3 {
                    break;
                }
                let active = f.problem(&weights, sigma, |_| true).strided(FIT_SAMPLES);
                iterations +=
                    lm::levenberg_marquardt(&mut theta, h, &active, &decay, s.max_iterations).1;
            }
            if scan == RUN_SCANS {
                break;
            }
            for (i, r) in residuals.iter_mut().enumerate() {
                *r = f.residual(&theta, h, i);
            }
            if flag_runs(&residuals, &weights, sigma, &mut in_runs) == 0 {
                break;
            }
        }
    }
    if !theta.iter().all(|x| x.is_finite()) {
        return Err("the optimiser produced non-finite weights".into());
    }
    Ok(FittedMlp {
        theta,
        weights,
        sigma,
        iterations,
    })
}

/// Most a sample's weight is raised to even out heading coverage. Lowering
/// the dense sectors' weight matters most; raising the sparse ones' much
/// further lets their noise through: at 8, the rectangles of
/// `SimConfig::harder_cases` score 0.73 degrees noise-free instead of 0.64,
/// and BROAD trial 07's held-out error 5.04 instead of 4.87.
const MAX_BALANCE: f64 = 2.0;

/// A least-squares weight factor per sample that makes every 10-degree
/// sector of reference heading count about alike, however long the vehicle
/// stayed there: a car driving rectangles has most samples at four headings
/// and few in the turns, and unbalanced the fit would give the turns up as
/// misfit (and then reject them). The factor is the average filled
/// sector's sample count over the sample's sector's, at most `MAX_BALANCE`,
/// then scaled to average 1 so the weight decay means the same. On an even
/// sweep every factor is about 1.
pub fn coverage_balance(sector: &[usize]) -> Vec<f64> {
    let mut count = [0usize; 36];
    for &k in sector {
        count[k.min(35)] += 1;
    }
    let filled = count.iter().filter(|&&c| c > 0).count().max(1);
    let share = sector.len() as f64 / filled as f64;
    let raw: Vec<f64> = sector
        .iter()
        .map(|&k| (share / count[k.min(35)] as f64).min(MAX_BALANCE))
        .collect();
    let mean = raw.iter().sum::<f64>() / raw.len().max(1) as f64;
    raw.iter().map(|b| b / mean).collect()
}

/// Cross-validated RMS (degrees) of a fitted network over the kept samples:
/// each fold is refitted, warm-started from the final weights, without its
/// samples, and predicts them.
fn cross_validate_mlp(
    f: &Features,
    fitted: &FittedMlp,
    s: &TrainSettings,
    sector: &[usize],
) -> f64 {
    let decay = decay_vector(fitted.theta.len(), s.weight_decay);
    let fold = |i: usize| sector[i] % CV_FOLDS;
    let mut errors = SectorRms::default();
    for k in 0..CV_FOLDS {
        let held_out: Vec<usize> = (0..sector.len())
            .filter(|&i| fold(i) == k && fitted.weights[i] > 0.0)
            .collect();
        if held_out.is_empty() {
            continue;
        }
        // Large data sets refit on a strided subset, so the estimate's cost
        // stays bounded; it is then slightly pessimistic.
        let train = f
            .problem(&fitted.weights, fitted.sigma, |i| fold(i) != k)
            .strided(CV_SAMPLES);
        let mut theta = fitted.theta.clone();
        lm::levenberg_marquardt(&mut theta, s.hidden, &train, &decay, CV_ITERATIONS);
        for &i in &held_out {
            errors.add(sector[i], f.residual(&theta, s.hidden, i) * f.unit_deg);
        }
    }
    errors.rms()
}

/// Cross-validated errors accumulated per 10-degree sector, so that the
/// estimate weighs every heading alike: a car that drove mostly straight
/// legs has most samples at four headings, and a per-sample RMS would
/// hide how badly the sparse turns are predicted.
struct SectorRms {
    sum: [f64; 36],
    count: [usize; 36],
}

impl Default for SectorRms {
    fn default() -> Self {
        SectorRms {
            sum: [0.0; 36],
            count: [0; 36],
        }
    }
}

impl SectorRms {
    fn add(&mut self, sector: usize, error_deg: f64) {
        let k = sector.min(35);
        self.sum[k] += error_deg * error_deg;
        self.count[k] += 1;
    }

    /// RMS over the sectors that have errors, each sector weighing alike.
    fn rms(&self) -> f64 {
        let means: Vec<f64> = (0..36)
            .filter(|&k| self.count[k] > 0)
            .map(|k| self.sum[k] / self.count[k] as f64)
            .collect();
        if means.is_empty() {
            0.0
        } else {
            (means.iter().sum::<f64>() / means.len() as f64).sqrt()
        }
    }
}

/// Restart `r` of the periodic network: restart 0 spreads the neurons'
/// preferred headings evenly round the circle; the others draw them.
fn periodic_start(hidden: usize, restart: usize, rng: &mut Rng) -> Vec<f64> {
    let h = hidden;
    let mut p = vec![0.0; lm::param_count(2, h)];
    let tau = std::f64::consts::TAU;
    for k in 0..h {
        let (phase, gain, bias) = if restart == 0 {
            (tau * k as f64 / h as f64, 2.0, 0.0)
        } else {
            (
                rng.range(0.0, tau),
                rng.range(1.0, 3.0),
                rng.range(-1.0, 1.0),
            )
        };
        p[k] = gain * phase.cos();
        p[h + k] = gain * phase.sin();
        p[2 * h + k] = bias;
    }
    p
}

/// Restart `r` of the scalar (paper) network: steps spread over [0, 1).
fn scalar_start(hidden: usize, restart: usize, rng: &mut Rng) -> Vec<f64> {
    let h = hidden;
    let mut p = vec![0.0; lm::param_count(1, h)];
    for k in 0..h {
        let (centre, gain) = if restart == 0 {
            ((k as f64 + 0.5) / h as f64, 2.0 * h as f64)
        } else {
            (rng.uniform(), rng.range(h as f64, 3.0 * h as f64))
        };
        p[k] = gain;
        p[h + k] = -gain * centre;
    }
    p
}

/// The harmonic model: robust (or plain) weighted least squares, and its
/// cross-validation by refitting without each fold.
fn fit_harmonic(
    cos: &[f64],
    sin: &[f64],
    data: &TrainData,
    start: Start,
    robustness: &Robustness,
    s: &TrainSettings,
) -> Result<TrainOutcome, String> {
    let order = s.harmonic_order;
    let singular = "the harmonic fit is singular (too few distinct headings for its order)";
    let (harmonic, weights, sigma, iterations) = if s.robust {
        let fit =
            harmonic::fit_robust(cos, sin, &data.correction, order, robustness).ok_or(singular)?;
        (
            fit.harmonic,
            fit.weights,
            fit.sigma,
            start.iterations + fit.rounds,
        )
    } else {
        let w = harmonic::balanced(&start.weights, robustness.balance);
        let fit = harmonic::fit_weighted(cos, sin, &data.correction, &w, order).ok_or(singular)?;
        (fit, start.weights, start.sigma, start.iterations + 1)
    };
    let residual = |h: &Harmonic, i: usize| wrap_pi(data.correction[i] - h.eval(cos[i], sin[i]));
    let fold = |i: usize| data.sector[i] % CV_FOLDS;
    let mut errors = SectorRms::default();
    for k in 0..CV_FOLDS {
        let w: Vec<f64> = (0..data.len())
            .map(|i| if fold(i) == k { 0.0 } else { weights[i] })
            .collect();
        let w = harmonic::balanced(&w, robustness.balance);
        let Some(fold_fit) = harmonic::fit_weighted(cos, sin, &data.correction, &w, order) else {
            continue;
        };
        for i in (0..data.len()).filter(|&i| fold(i) == k && weights[i] > 0.0) {
            errors.add(data.sector[i], residual(&fold_fit, i).to_degrees());
        }
    }
    let sigma = if s.robust {
        sigma
    } else {
        let r: Vec<f64> = (0..data.len()).map(|i| residual(&harmonic, i)).collect();
        mad_sigma(&r, SIGMA_FLOOR)
    };
    Ok(TrainOutcome {
        correction: Correction::Harmonic {
            offset_deg: s.offset_deg,
            harmonic,
        },
        weights,
        sigma,
        iterations,
        cv_rms_deg: errors.rms(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    fn data_from(f: impl Fn(f64) -> f64, n: usize) -> TrainData {
        let mut d = TrainData::default();
        for i in 0..n {
            let x = i as f64 / n as f64 * TAU;
            d.compass_rad.push(x);
            d.correction.push(f(x));
            d.reference_turns.push(((x + f(x)) / TAU).rem_euclid(1.0));
            d.sector.push(i * 36 / n);
        }
        d
    }

    fn settings(model: ModelKind) -> TrainSettings {
        TrainSettings {
            model,
            hidden: 12,
            harmonic_order: 4,
            restarts: 2,
            max_iterations: 200,
            weight_decay: 1e-3,
            robust: true,
            seed: 1,
            offset_deg: 0.0,
        }
    }

    fn correction_at(c: &Correction, x: f64) -> f64 {
        c.eval_deg(x.to_degrees()).0.to_radians()
    }

    #[test]
    fn every_model_fits_a_smooth_periodic_correction() {
        let f = |x: f64| 0.3 * x.sin() + 0.1 * (2.0 * x).cos() - 0.05;
        let d = data_from(f, 400);
        for (model, tol) in [(ModelKind::Network, 2e-3), (ModelKind::Harmonic, 1e-9)] {
            let out = fit(&d, &settings(model)).unwrap();
            for i in 0..d.len() {
                let got = correction_at(&out.correction, d.compass_rad[i]);
                assert!(
                    (got - d.correction[i]).abs() < tol,
                    "{model:?}: {got} vs {}",
                    d.correction[i]
                );
            }
            assert!(out.iterations > 0);
            assert!(out.cv_rms_deg < 0.5, "{model:?}: cv {}", out.cv_rms_deg);
        }
    }

    #[test]
    fn the_paper_network_breaks_at_the_seam() {
        // A constant correction of 40 degrees: the true heading as a function
        // of the compass heading jumps from 360 to 0 at compass 320. With
        // noisy compass headings, samples near the jump have targets near 0
        // and near 1 turn, and least squares averages them.
        let mut d = data_from(|_| 40f64.to_radians(), 720);
        let mut rng = Rng::new(3);
        for i in 0..d.len() {
            let noise = 1.5f64.to_radians() * rng.normal();
            d.compass_rad[i] = (d.compass_rad[i] + noise).rem_euclid(TAU);
            d.correction[i] -= noise;
        }
        let s = TrainSettings {
            robust: false,
            weight_decay: 0.0,
            ..settings(ModelKind::PaperNetwork)
        };
        let out = fit(&d, &s).unwrap();
        let err = |x_deg: f64| {
            let (corr, _) = out.correction.eval_deg(x_deg);
            crate::angle::wrap_180(corr - 40.0).abs()
        };
        assert!(
            err(100.0) < 2.0,
            "far from the seam it fits: {}",
            err(100.0)
        );
        let worst = (0..400)
            .map(|k| err(300.0 + k as f64 * 0.1))
            .fold(0.0, f64::max);
        assert!(worst > 20.0, "at the seam it cannot: {worst}");
    }

    #[test]
    fn coverage_balance_evens_out_sectors_and_averages_one() {
        // An even sweep: every factor 1.
        let even: Vec<usize> = (0..720).map(|i| i / 20).collect();
        assert!(coverage_balance(&even)
            .iter()
            .all(|b| (b - 1.0).abs() < 1e-12));
        // Long legs in four sectors, two samples in each other sector.
        let mut sector = vec![];
        for leg in [1, 10, 19, 28] {
            sector.extend(std::iter::repeat_n(leg, 200));
        }
        for k in (0..36).filter(|k| k % 9 != 1) {
            sector.extend([k, k]);
        }
        let b = coverage_balance(&sector);
        let mean = b.iter().sum::<f64>() / b.len() as f64;
        assert!((mean - 1.0).abs() < 1e-12);
        // The average filled sector has 864 / 36 = 24 samples: a leg's
        // factor is 24 / 200, a turn's 24 / 2 = 12, capped.
        let (leg, turn) = (b[0], b[b.len() - 1]);
        let want = MAX_BALANCE / (24.0 / 200.0);
        assert!((turn / leg - want).abs() < 1e-9, "{turn} / {leg}");
    }

    #[test]
    fn is_deterministic() {
        let d = data_from(|x| 0.2 * (x + 0.3).sin(), 200);
        let a = fit(&d, &settings(ModelKind::Network)).unwrap();
        let b = fit(&d, &settings(ModelKind::Network)).unwrap();
        assert_eq!(a.correction, b.correction);
        assert_eq!(a.iterations, b.iterations);
        assert_eq!(a.cv_rms_deg.to_bits(), b.cv_rms_deg.to_bits());
    }

    #[test]
    fn rejects_a_disturbed_stretch() {
        let f = |x: f64| 0.3 * x.sin();
        let mut d = data_from(f, 480);
        for t in d.correction.iter_mut().skip(200).take(15) {
            *t += 0.4;
        }
        for model in [ModelKind::Network, ModelKind::Harmonic] {
            let out = fit(&d, &settings(model)).unwrap();
            assert!(out.weights[200..215].iter().all(|&w| w == 0.0), "{model:?}");
            let got = correction_at(&out.correction, d.compass_rad[207]);
            assert!(
                (got - f(d.compass_rad[207])).abs() < 5e-3,
                "{model:?}: {got}"
            );
        }
    }
}
