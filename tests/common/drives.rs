//! Replays of simulated real drives ([`magcal::sim::drive_draw`]) as a user
//! runs them, shared by `tests/drives.rs` and `examples/drives.rs`:
//! - **half split**: every referenced reading of the first half added with
//!   `add_mag_sample`, one training, the second half corrected;
//! - **online**: every `STEP_S` seconds the window (the newest
//!   `WINDOW_S` seconds of referenced readings) trains, and the next
//!   `STEP_S` seconds are corrected with the model in use (a refused
//!   training keeps the one before), before they are added;
//! - **a fit that knows the truth**: plain least squares of the levelled
//!   field with tilt terms on the same samples, less the ones a switched
//!   load disturbed and (online) those from before the signature change.
//!
//! Errors are against the true heading each reading measured, the second's
//! mean ([`DriveSample::mean_true_deg`]): a 1 Hz mean trails the heading at
//! the end of its second by half the second's turn, whatever calibrates it.
//!
//! A reading is referenced when the car moves faster than `MIN_SPEED_MPS`:
//! the course of a slower car is noise (see the guide, docs/real-drives.md).
#![allow(dead_code)]
// The least-squares solve indexes rows and columns as the algebra does.
#![allow(clippy::needless_range_loop)]

use magcal::sim::{Drive, DriveSample};
use magcal::{level, wrap_180, wrap_360, Calibrator, Config, Error, TrainReport};

/// Slowest speed whose GNSS course is taken as the reference, m/s.
pub const MIN_SPEED_MPS: f64 = 2.0;
/// Seconds between online refits, and seconds of readings each sees.
pub const STEP_S: usize = 60;
pub const WINDOW_S: usize = 600;

/// Whether a reading's course is used as its reference.
pub fn referenced(s: &DriveSample) -> bool {
    s.speed_mps >= MIN_SPEED_MPS
}

/// Errors and accuracies of the readings a replay corrected, and how many
/// it was asked to correct.
#[derive(Debug, Clone, Default)]
pub struct Scored {
    /// Readings scored.
    pub total: usize,
    /// True heading error of each corrected reading, degrees.
    pub errors: Vec<f64>,
    /// The accuracy each corrected reading was given, degrees (NaN where
    /// the corrector gives none).
    pub accuracies: Vec<f64>,
}

impl Scored {
    fn push(&mut self, error: f64, accuracy: f64) {
        self.errors.push(error);
        self.accuracies.push(accuracy);
    }

    /// The share of readings corrected, 0 to 1.
    pub fn corrected(&self) -> f64 {
        self.errors.len() as f64 / self.total.max(1) as f64
    }

    /// The `q`-quantile of the absolute errors.
    pub fn quantile(&self, q: f64) -> f64 {
        let mut e: Vec<f64> = self.errors.iter().map(|e| e.abs()).collect();
        if e.is_empty() {
            return f64::NAN;
        }
        e.sort_by(f64::total_cmp);
        e[((e.len() - 1) as f64 * q).round() as usize]
    }

    /// The median absolute error.
    pub fn median(&self) -> f64 {
        self.quantile(0.5)
    }

    /// RMS error.
    pub fn rms(&self) -> f64 {
        (self.errors.iter().map(|e| e * e).sum::<f64>() / self.errors.len().max(1) as f64).sqrt()
    }

    /// The share of corrected readings within `k` times their accuracy.
    pub fn within(&self, k: f64) -> f64 {
        let n = self.errors.len().max(1) as f64;
        self.errors
            .iter()
            .zip(&self.accuracies)
            .filter(|(e, a)| e.abs() <= k * **a)
            .count() as f64
            / n
    }
}

/// How a replay feeds its readings to the calibrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feed {
    /// The readings at `MIN_SPEED_MPS` or faster, with `add_mag_sample`.
    Gated,
    /// The same with `add_mag_sample_with_accuracy`, the receiver's
    /// stated course accuracy.
    GatedWithAccuracy,
    /// Every reading with `add_mag_sample_with_accuracy`, no speed gate:
    /// the stated accuracy alone weighs them (a stopped receiver's 180
    /// keeps its reading without a reference).
    AllWithAccuracy,
}

/// Adds `s` to `cal` as `feed` says; false where the feed leaves it out.
pub fn add(cal: &mut Calibrator, s: &DriveSample, feed: Feed) -> bool {
    match feed {
        Feed::Gated | Feed::GatedWithAccuracy if !referenced(s) => return false,
        Feed::Gated => cal.add_mag_sample(s.mag, s.roll_deg, s.pitch_deg, s.course_deg),
        _ => cal.add_mag_sample_with_accuracy(
            s.mag,
            s.roll_deg,
            s.pitch_deg,
            s.course_deg,
            s.course_accuracy_deg,
        ),
    }
    .expect("finite reading");
    true
}

/// A calibrator with `config` fed the readings of `samples` as `feed` says.
fn fed(config: &Config, samples: &[DriveSample], feed: Feed) -> Calibrator {
    let mut cal = Calibrator::new(config.clone()).expect("valid config");
    for s in samples {
        add(&mut cal, s, feed);
    }
    cal
}

/// Corrects `s` with `cal`'s model, if it has one, into `scored`.
fn score(cal: &Calibrator, s: &DriveSample, scored: &mut Scored) {
    scored.total += 1;
    if let Ok((h, acc)) = cal.correct_mag_with_accuracy(s.mag, s.roll_deg, s.pitch_deg) {
        scored.push(wrap_180(h - s.mean_true_deg), acc);
    }
}

/// The half split: trained once on the first half, the second corrected.
pub fn half_split(drive: &Drive, config: &Config) -> (Result<TrainReport, Error>, Scored) {
    half_split_fed(drive, config, Feed::Gated)
}

/// [`half_split`], the readings fed as `feed` says.
pub fn half_split_fed(
    drive: &Drive,
    config: &Config,
    feed: Feed,
) -> (Result<TrainReport, Error>, Scored) {
    let n = drive.samples.len();
    let (first, second) = drive.samples.split_at(n / 2);
    let mut cal = fed(config, first, feed);
    let report = cal.train();
    let mut scored = Scored::default();
    for s in second {
        score(&cal, s, &mut scored);
    }
    (report, scored)
}

/// The half split of the fit that knows the truth: the first half's clean
/// referenced readings of the regime the second half starts in.
pub fn half_split_truth(drive: &Drive) -> Scored {
    let n = drive.samples.len();
    let regime = drive.samples[n / 2].changed;
    let fit = LinearFit::new(
        drive.samples[..n / 2]
            .iter()
            .enumerate()
            .filter(|(i, s)| referenced(s) && drive.clean(*i) && s.changed == regime)
            .map(|(_, s)| s),
    );
    let mut scored = Scored::default();
    for s in &drive.samples[n / 2..] {
        scored.total += 1;
        if let Some(h) = fit.as_ref().and_then(|f| f.heading(s)) {
            scored.push(wrap_180(h - s.mean_true_deg), f64::NAN);
        }
    }
    scored
}

/// What an online replay did.
#[derive(Debug, Clone, Default)]
pub struct Online {
    /// The readings it corrected.
    pub scored: Scored,
    /// The same readings corrected by the fit that knows the truth, refitted
    /// at every step on the window's clean samples of the current regime.
    pub truth: Scored,
    /// Refits made, and refused.
    pub refits: usize,
    pub refused: usize,
    /// Each refusal's message.
    pub reasons: Vec<String>,
    /// Errors and accuracies over time: `(time s, error, accuracy)`.
    pub trace: Vec<(f64, f64, f64)>,
    /// Seconds from which the readings so far have turned through 180
    /// degrees of heading.
    pub turned_half_at: usize,
}

/// The online replay with `config` (its `max_samples` is the window).
pub fn online(drive: &Drive, config: &Config) -> Online {
    online_fed(drive, config, Feed::Gated)
}

/// [`online`], the readings fed as `feed` says.
pub fn online_fed(drive: &Drive, config: &Config, feed: Feed) -> Online {
    let mut out = Online::default();
    let mut cal = Calibrator::new(config.clone()).expect("valid config");
    let mut truth: Option<LinearFit> = None;
    let n = drive.samples.len();
    let mut seen = vec![];
    out.turned_half_at = n;
    for (t, s) in drive.samples.iter().enumerate() {
        if t > 0 && t % STEP_S == 0 {
            out.refits += 1;
            if let Err(e) = cal.train() {
                out.refused += 1;
                out.reasons.push(e.to_string());
            }
            let from = t.saturating_sub(WINDOW_S);
            let regime = drive.samples[t - 1].changed;
            truth = LinearFit::new(
                (from..t)
                    .filter(|&i| {
                        let x = &drive.samples[i];
                        referenced(x) && drive.clean(i) && x.changed == regime
                    })
                    .map(|i| &drive.samples[i]),
            )
            .or(truth);
        }
        let before = out.scored.errors.len();
        score(&cal, s, &mut out.scored);
        if out.scored.errors.len() > before {
            let (e, a) = (out.scored.errors[before], out.scored.accuracies[before]);
            out.trace.push((s.time_s, e, a));
        }
        out.truth.total += 1;
        if let Some(h) = truth.as_ref().and_then(|f| f.heading(s)) {
            out.truth.push(wrap_180(h - s.mean_true_deg), f64::NAN);
        }
        if add(&mut cal, s, feed) && referenced(s) {
            seen.push(s.course_deg);
            if out.turned_half_at == n
                && magcal::sim::largest_gap_deg(seen.iter().copied()) <= 180.0
            {
                out.turned_half_at = t;
            }
        }
    }
    out
}

/// Plain least squares of the levelled field on `(cos psi, sin psi, 1, sin
/// pitch, sin roll)` against the course: hard and soft iron with tilt
/// terms, no robustness, no gates.
pub struct LinearFit {
    /// Rows x and y of the coefficients.
    coef: [[f64; 5]; 2],
}

impl LinearFit {
    /// The fit of `samples`, `None` when they do not fix it.
    pub fn new<'a>(samples: impl Iterator<Item = &'a DriveSample>) -> Option<LinearFit> {
        let mut ata = [[0.0; 5]; 5];
        let mut atb = [[0.0; 5]; 2];
        let mut n = 0;
        for s in samples {
            let m = level(s.mag, s.roll_deg, s.pitch_deg).ok()?;
            let a = row(s.course_deg, s);
            for r in 0..5 {
                for c in 0..5 {
                    ata[r][c] += a[r] * a[c];
                }
                atb[0][r] += a[r] * m.x;
                atb[1][r] += a[r] * m.y;
            }
            n += 1;
        }
        if n < 10 {
            return None;
        }
        let scale = (0..5).map(|k| ata[k][k]).sum::<f64>() / 5.0;
        for k in 0..5 {
            ata[k][k] += 1e-9 * scale;
        }
        let x = solve(ata, atb[0])?;
        let y = solve(ata, atb[1])?;
        Some(LinearFit { coef: [x, y] })
    }

    /// The true heading of a reading, degrees.
    pub fn heading(&self, s: &DriveSample) -> Option<f64> {
        let m = level(s.mag, s.roll_deg, s.pitch_deg).ok()?;
        let [x, y] = &self.coef;
        let t = row(0.0, s);
        let dx = m.x - x[2] - x[3] * t[3] - x[4] * t[4];
        let dy = m.y - y[2] - y[3] * t[3] - y[4] * t[4];
        let (a, b, c, d) = (x[0], x[1], y[0], y[1]);
        let det = a * d - b * c;
        if det.abs() < 1e-12 {
            return None;
        }
        let (u, v) = ((d * dx - b * dy) / det, (-c * dx + a * dy) / det);
        Some(wrap_360(v.atan2(u).to_degrees()))
    }
}

fn row(psi_deg: f64, s: &DriveSample) -> [f64; 5] {
    let (sp, cp) = psi_deg.to_radians().sin_cos();
    [
        cp,
        sp,
        1.0,
        s.pitch_deg.to_radians().sin(),
        s.roll_deg.to_radians().sin(),
    ]
}

/// Gaussian elimination with partial pivoting.
fn solve(mut a: [[f64; 5]; 5], mut b: [f64; 5]) -> Option<[f64; 5]> {
    for k in 0..5 {
        let p = (k..5).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))?;
        if a[p][k].abs() < 1e-300 {
            return None;
        }
        a.swap(k, p);
        b.swap(k, p);
        for i in k + 1..5 {
            let f = a[i][k] / a[k][k];
            for j in k..5 {
                a[i][j] -= f * a[k][j];
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = [0.0; 5];
    for k in (0..5).rev() {
        x[k] = (b[k] - (k + 1..5).map(|j| a[k][j] * x[j]).sum::<f64>()) / a[k][k];
    }
    Some(x)
}

/// The half split without a reference: every reading of the first half
/// added with `add_field_sample` (the shape alone calibrates), the one
/// constant offset between magnetic and true heading then fixed from the
/// first half's referenced readings, and the second half corrected.
pub fn half_split_unreferenced(
    drive: &Drive,
    config: &Config,
) -> (Result<TrainReport, Error>, Scored) {
    let n = drive.samples.len();
    let (first, second) = drive.samples.split_at(n / 2);
    let mut cal = Calibrator::new(config.clone()).expect("valid config");
    for s in first {
        cal.add_field_sample(s.mag, s.roll_deg, s.pitch_deg)
            .expect("finite reading");
    }
    let report = cal.train();
    let mut scored = Scored::default();
    if report.is_err() {
        scored.total = second.len();
        return (report, scored);
    }
    let offset = magcal::wrap_180(
        first
            .iter()
            .filter(|s| referenced(s))
            .filter_map(|s| {
                cal.correct_mag(s.mag, s.roll_deg, s.pitch_deg)
                    .ok()
                    .map(|h| wrap_180(s.course_deg - h).to_radians())
            })
            .fold((0.0f64, 0.0f64), |(c, s), e| (c + e.cos(), s + e.sin()))
            .pipe(|(c, s)| s.atan2(c).to_degrees()),
    );
    for s in second {
        scored.total += 1;
        if let Ok((h, acc)) = cal.correct_mag_with_accuracy(s.mag, s.roll_deg, s.pitch_deg) {
            scored.push(wrap_180(h + offset - s.mean_true_deg), acc);
        }
    }
    (report, scored)
}

/// `f(self)`, for a value at the end of a chain.
trait Pipe: Sized {
    fn pipe<T>(self, f: impl FnOnce(Self) -> T) -> T {
        f(self)
    }
}
impl<T> Pipe for T {}
