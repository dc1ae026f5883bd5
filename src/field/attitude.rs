//! How a field model's heading error grows as a reading's attitude departs
//! from the training's usual one, so that the accuracy is honest in turns.
//!
//! A phone or IMU that takes its tilt from the accelerometer alone is pulled
//! by every turn and brake: in a car turning at 20 deg/s at 10 m/s the
//! accelerometer leans by about 20 degrees, the levelling rotates the
//! Earth's field by as much, and the vertical field (twice the horizontal
//! at mid latitudes) swings the heading by tens of degrees. Nothing in one
//! reading says whether its tilt is right, but the training window says how
//! the residuals grew with the attitude's departure `d` from its median:
//! their variance is fitted as `s0^2 + g^2 d^2` over quantile groups of
//! `d`, every sample counted (the turns the robust fit rejected are the
//! point). A vehicle whose tilt is measured right (an AHRS) shows no growth
//! and gets `g = 0`; one whose residuals grow with the pull gets the growth
//! it showed.

use serde::{Deserialize, Serialize};

/// Fewest samples whose residuals fix the growth.
const MIN_SAMPLES: usize = 60;

/// Upper edges (quantiles of the departure) of the groups whose residual
/// spreads are compared: the bulk, then ever fewer and larger departures.
const GROUPS: [f64; 4] = [0.5, 0.75, 0.9, 1.0];

/// How many times the bulk's spread the largest departures' must be for
/// the residuals to count as growing with the attitude (the groups'
/// spreads scatter by 10-40 % where nothing grows).
const GROWTH: f64 = 1.5;

/// Smallest RMS departure (degrees) of the largest departures' group for a
/// pull: within a few degrees a phone's tilt is as good as its
/// accelerometer's bias and a mount's wobble, and residuals that grow with
/// such departures grow with something else (the heading, the time).
const MIN_PULL_DEG: f64 = 3.0;

/// A Gaussian's standard deviation over its median absolute value: each
/// group's spread is its median absolute residual so scaled, which a
/// minority of disturbed readings in a group moves little, and a majority
/// pulled by turns moves fully.
const MAD_TO_SD: f64 = 1.4826;

/// The growth of a heading's error with the attitude's departure from the
/// training's median attitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct AttitudeSpread {
    /// The training's median roll and pitch, degrees.
    centre_deg: [f64; 2],
    /// `g`: radians of heading error per radian of departure (standard
    /// deviation).
    gain: f64,
    /// The mean squared departure of the kept samples, radians squared:
    /// what the cross-validated error already counts.
    trained: f64,
}

impl AttitudeSpread {
    /// The growth shown by `rows`, `(roll_deg, pitch_deg, residual_rad,
    /// kept)` of every sample of the window; `None` for too few samples or
    /// kept ones, and where the residuals do not grow.
    pub(crate) fn of(rows: impl Iterator<Item = (f64, f64, f64, bool)>) -> Option<AttitudeSpread> {
        let rows: Vec<(f64, f64, f64, bool)> = rows
            .filter(|r| r.0.is_finite() && r.1.is_finite() && r.2.is_finite())
            .collect();
        let kept: Vec<&(f64, f64, f64, bool)> = rows.iter().filter(|r| r.3).collect();
        if rows.len() < MIN_SAMPLES || kept.len() < MIN_SAMPLES / 2 {
            return None;
        }
        let centre_deg = [
            median(&mut kept.iter().map(|r| r.0).collect::<Vec<_>>()),
            median(&mut kept.iter().map(|r| r.1).collect::<Vec<_>>()),
        ];
        let departure = |roll: f64, pitch: f64| departure2(centre_deg, roll, pitch);
        let mut by_departure: Vec<(f64, f64)> = rows
            .iter()
            .map(|&(roll, pitch, e, _)| (departure(roll, pitch), e.abs()))
            .collect();
        by_departure.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Each group: its mean squared departure and its squared spread.
        let n = by_departure.len();
        let mut groups = Vec::with_capacity(GROUPS.len());
        let mut from = 0;
        for q in GROUPS {
            let to = ((q * n as f64).round() as usize).clamp(from, n);
            if to - from >= MIN_SAMPLES / 6 {
                let g = &by_departure[from..to];
                let d2 = g.iter().map(|r| r.0).sum::<f64>() / g.len() as f64;
                let mut e: Vec<f64> = g.iter().map(|r| r.1).collect();
                let s = MAD_TO_SD * median(&mut e);
                groups.push((g.len() as f64, d2, s * s));
            }
            from = to;
        }
        // Growth no larger than the groups' own scatter is no growth, and
        // departures no larger than an accelerometer's bias are no pull.
        let (bulk, top) = (groups.first()?, groups.last()?);
        if top.2 <= GROWTH * GROWTH * bulk.2 || top.1 < MIN_PULL_DEG.to_radians().powi(2) {
            return None;
        }
        // The weighted least-squares slope of spread^2 on departure^2.
        let w: f64 = groups.iter().map(|g| g.0).sum();
        let mx = groups.iter().map(|g| g.0 * g.1).sum::<f64>() / w;
        let my = groups.iter().map(|g| g.0 * g.2).sum::<f64>() / w;
        let sxx: f64 = groups.iter().map(|g| g.0 * (g.1 - mx) * (g.1 - mx)).sum();
        let sxy: f64 = groups.iter().map(|g| g.0 * (g.1 - mx) * (g.2 - my)).sum();
        if sxx <= 0.0 || sxy <= 0.0 {
            return None;
        }
        let gain = (sxy / sxx).sqrt();
        let trained = kept.iter().map(|r| departure(r.0, r.1)).sum::<f64>() / kept.len() as f64;
        let spread = AttitudeSpread {
            centre_deg,
            gain,
            trained,
        };
        spread.is_valid().then_some(spread)
    }

    /// The standard deviation (radians) of the heading of a reading at
    /// `roll_deg`, `pitch_deg` beyond what the training's samples had: zero
    /// up to their mean departure, then growing with it.
    #[inline]
    pub(crate) fn excess_sd_rad(&self, roll_deg: f64, pitch_deg: f64) -> f64 {
        let excess = departure2(self.centre_deg, roll_deg, pitch_deg) - self.trained;
        if excess > 0.0 {
            self.gain * excess.sqrt()
        } else {
            0.0
        }
    }

    /// The training's median roll and pitch (degrees), the gain and the
    /// kept samples' mean squared departure (radians squared), as the C
    /// export writes them.
    pub(crate) fn parts(&self) -> ([f64; 2], f64, f64) {
        (self.centre_deg, self.gain, self.trained)
    }

    /// Whether every number is finite and in range (a loaded file's).
    pub(crate) fn is_valid(&self) -> bool {
        self.centre_deg
            .iter()
            .all(|c| c.is_finite() && c.abs() <= 180.0)
            && self.gain.is_finite()
            && self.gain >= 0.0
            && self.trained.is_finite()
            && self.trained >= 0.0
    }
}

/// The squared departure (radians squared) of an attitude from `centre_deg`.
#[inline]
fn departure2(centre_deg: [f64; 2], roll_deg: f64, pitch_deg: f64) -> f64 {
    let dr = (roll_deg - centre_deg[0]).to_radians();
    let dp = (pitch_deg - centre_deg[1]).to_radians();
    dr * dr + dp * dp
}

fn median(v: &mut [f64]) -> f64 {
    quantile(v, 0.5)
}

/// The `q`-quantile of `v` (reordered), by rank.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    let k = ((v.len() - 1) as f64 * q).round() as usize;
    *v.select_nth_unstable_by(k, f64::total_cmp).1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Residuals drawn with a spread `s0` plus `g` per radian of departure.
    fn rows(g: f64, n: usize) -> Vec<(f64, f64, f64, bool)> {
        let mut rng = Rng::new(7);
        (0..n)
            .map(|i| {
                // A mount at roll 8, pitch -3; every tenth second a turn
                // leans the accelerometer by up to 25 degrees.
                let lean = if i % 10 == 0 {
                    25.0 * rng.uniform()
                } else {
                    1.0 * rng.normal()
                };
                let (roll, pitch) = (8.0 + lean, -3.0 + rng.normal());
                let d = departure2([8.0, -3.0], roll, pitch).sqrt();
                let sd = (0.03f64.powi(2) + (g * d).powi(2)).sqrt();
                (roll, pitch, sd * rng.normal(), i % 10 != 0)
            })
            .collect()
    }

    #[test]
    fn the_growth_shown_is_found() {
        // The simulated drives' growth is 0.3-0.6. A group's median
        // understates a group whose departures vary within it (a scale
        // mixture: here the top tenth leans anywhere from 0 to 25 degrees)
        // by about a fifth.
        let s = AttitudeSpread::of(rows(0.6, 4000).into_iter()).expect("grows");
        assert!((0.42..=0.66).contains(&s.gain), "gain {}", s.gain);
        assert!((s.centre_deg[0] - 8.0).abs() < 0.2 && (s.centre_deg[1] + 3.0).abs() < 0.2);
        // Nothing at the mount's attitude; a 20-degree lean about 0.6 x 20.
        assert_eq!(s.excess_sd_rad(8.0, -3.0), 0.0);
        let lean = s.excess_sd_rad(28.0, -3.0).to_degrees();
        assert!((8.0..=13.5).contains(&lean), "{lean}");
    }

    #[test]
    fn no_growth_none() {
        // Residuals that do not grow: no term (or a negligible one).
        match AttitudeSpread::of(rows(0.0, 4000).into_iter()) {
            None => {}
            Some(s) => assert!(s.gain < 0.15, "gain {}", s.gain),
        }
        assert!(AttitudeSpread::of(rows(1.5, 40).into_iter()).is_none());
    }

    #[test]
    fn departures_within_an_accelerometers_bias_are_no_pull() {
        // Residuals that grow steeply over departures of a degree or two (a
        // car circling, its roll following its heading): left alone.
        let small: Vec<_> = rows(0.6, 4000)
            .into_iter()
            .map(|(r, p, e, k)| (8.0 + (r - 8.0) / 10.0, -3.0 + (p + 3.0) / 10.0, e, k))
            .collect();
        assert!(AttitudeSpread::of(small.into_iter()).is_none());
    }
}
