//! Disturbed runs: stretches of consecutive samples offset alike.
//!
//! A disturbance lasts: a magnet placed near the sensor or a truck driving
//! past offsets every sample of a stretch by about the same amount. One such
//! sample can hide in the noise, where the Tukey weights cannot tell it from
//! a clean one, but the mean residual of the stretch cannot: over `m`
//! samples the noise averages down by `sqrt(m)` and the offset does not.
//! This scan looks for such stretches in time order (the order samples were
//! added), so it works whatever headings the vehicle turned through.

/// Run lengths scanned, in kept samples.
const RUN_LENGTHS: [usize; 9] = [4, 6, 8, 12, 16, 24, 32, 48, 64];
/// The lower quartile of `|x|` for Gaussian `x`, in sigmas: the spread of
/// the run means is read off there, below the disturbed runs.
const QUARTILE_TO_SIGMA: f64 = 0.3186;
/// How many standard errors a run's mean residual must be from zero. Six
/// keeps false alarms negligible (about 2e-9 per window on Gaussian noise)
/// even over a million samples and nine run lengths.
const RUN_Z: f64 = 6.0;
/// Smallest offset a run must have, in noise sigmas. The model's own smooth
/// misfit also gives runs of like-signed residuals; on noise-free data they
/// would be significant at any length, but they stay below the spread they
/// themselves set (`sigma`), so this keeps them.
const MIN_OFFSET_SIGMAS: f64 = 1.0;

/// Marks in `flagged` the kept samples (`weights[i] > 0`) of runs of
/// consecutive kept samples whose mean residual is significantly off zero,
/// and returns how many it newly marked. `sigma` is the residuals' robust
/// noise scale. Runs are taken greedily, the most significant first, each
/// only if it overlaps none taken before, so a run is marked at its own
/// length and its clean neighbours are not. One pass over the samples per
/// run length, whatever the number of runs.
///
/// Real noise is rarely independent from sample to sample (a vehicle's
/// tilt, a hand's sway), and then runs of every length look significant
/// against `sigma / sqrt(m)`. So the standard error of a run's mean is also
/// measured: the spread of all the run means of that length, read off
/// their lower quartile, which the disturbed runs, being a minority, do not
/// reach. The larger of the two is used.
pub(crate) fn flag_runs(
    residuals: &[f64],
    weights: &[f64],
    sigma: f64,
    flagged: &mut [bool],
) -> usize {
    // (Indices as u32: a window holds at most 10^7 samples.)
    let kept: Vec<u32> = (0..residuals.len())
        .filter(|&i| weights[i] > 0.0 && !flagged[i])
        .map(|i| i as u32)
        .collect();
    let mut prefix = Vec::with_capacity(kept.len() + 1);
    prefix.push(0.0);
    for &i in &kept {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + residuals[i as usize]);
    }
    // (excess over the limit, start, length) of every significant run
    // (16 bytes each: a million samples with an eighth disturbed give a
    // quarter of a million).
    let mut candidates: Vec<(f64, u32, u8)> = vec![];
    for m in RUN_LENGTHS {
        if m > kept.len() {
            break;
        }
        // A run's sum; its mean is the sum over `m`, a division made only
        // where it is needed (dividing by `m` keeps the order of the
        // magnitudes, so the quartile of the means is the quartile of the
        // sums over `m`).
        let sum = |s: usize| prefix[s + m] - prefix[s];
        // The lower quartile of the run means' magnitudes, without a copy
        // of them; in a large window, of the runs starting at every k-th
        // kept sample, as many as a model's fit sees (a spread read off
        // fifty thousand run means is as good as off a million).
        let starts = kept.len() - m + 1;
        let every = crate::solve::subset::fit_stride(starts);
        let sampled = starts.div_ceil(every);
        let q = sampled / 4;
        let [quartile, _] =
            crate::robust::smallest_abs(sampled, |j| sum(j * every), |_| true, |_| [q, q])
                .expect("at least one run start");
        let measured = quartile / m as f64 / QUARTILE_TO_SIGMA;
        let independent = sigma / (m as f64).sqrt();
        let limit = (RUN_Z * independent.max(measured)).max(MIN_OFFSET_SIGMAS * sigma);
        // Below this a run's mean is surely within the limit (room for the
        // rounding of the mean and of the bound).
        let surely_within = limit * m as f64 * (1.0 - 1e-12);
        for start in 0..starts {
            if sum(start).abs() > surely_within {
                let excess = (sum(start) / m as f64).abs() / limit;
                if excess > 1.0 {
                    candidates.push((excess, start as u32, m as u8));
                }
            }
        }
    }
    // (Every candidate differs in start or length, so the order is total
    // and an unstable sort gives it.)
    candidates.sort_unstable_by(|a, b| {
        (b.0.total_cmp(&a.0))
            .then(a.1.cmp(&b.1))
            .then(a.2.cmp(&b.2))
    });
    let mut taken = vec![false; kept.len()];
    let mut newly = 0;
    for (_, start, m) in candidates {
        let (start, m) = (start as usize, m as usize);
        if taken[start..start + m].iter().any(|&t| t) {
            continue;
        }
        taken[start..start + m].iter_mut().for_each(|t| *t = true);
        for &i in &kept[start..start + m] {
            flagged[i as usize] = true;
        }
        newly += m;
    }
    newly
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn finds_an_offset_stretch_the_noise_hides() {
        let mut rng = Rng::new(7);
        let n = 2000;
        let mut r: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        // 20 samples offset by 2 sigma: most are inside a 3-sigma cut, but
        // the mean of 16 of them is 8 standard errors off.
        for x in &mut r[700..720] {
            *x += 2.0;
        }
        let w = vec![1.0; n];
        let mut flagged = vec![false; n];
        let newly = flag_runs(&r, &w, 1.0, &mut flagged);
        assert_eq!(newly, flagged.iter().filter(|&&f| f).count());
        let inside = flagged[700..720].iter().filter(|&&f| f).count();
        assert!(inside >= 16, "found {inside} of 20");
        let outside = flagged.iter().filter(|&&f| f).count() - inside;
        assert!(outside <= 8, "{outside} false alarms");
        // A second scan with the run flagged finds nothing new.
        assert_eq!(flag_runs(&r, &w, 1.0, &mut flagged), 0);
    }

    /// In a window of 300,000 the spread is read off every 6th run's mean:
    /// stretches the noise hides are found as in a small window, and
    /// slowly wandering noise is left alone.
    #[test]
    fn a_large_window_reads_the_spread_off_a_subset_of_runs() {
        let mut rng = Rng::new(17);
        let n = 300_000;
        let mut r: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let stretches: Vec<usize> = (0..30).map(|k| 5000 + k * 9973).collect();
        for &s in &stretches {
            for x in &mut r[s..s + 20] {
                *x += 2.0;
            }
        }
        let mut flagged = vec![false; n];
        flag_runs(&r, &vec![1.0; n], 1.0, &mut flagged);
        let inside: usize = stretches
            .iter()
            .map(|&s| flagged[s..s + 20].iter().filter(|&&f| f).count())
            .sum();
        assert!(inside >= 30 * 16, "found {inside} of 600");
        let outside = flagged.iter().filter(|&&f| f).count() - inside;
        assert!(outside <= 30 * 8, "{outside} false alarms");
        leaves_wandering_noise_alone(n, 18);
    }

    #[test]
    fn leaves_pure_noise_and_rejected_samples_alone() {
        let mut rng = Rng::new(8);
        let n = 20_000;
        let mut r: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let mut w = vec![1.0; n];
        // Samples the per-sample cut already rejected do not count.
        for i in 100..200 {
            r[i] = 50.0;
            w[i] = 0.0;
        }
        let mut flagged = vec![false; n];
        assert_eq!(flag_runs(&r, &w, 1.0, &mut flagged), 0);
    }

    #[test]
    fn leaves_correlated_noise_alone() {
        leaves_wandering_noise_alone(5000, 9);
    }

    /// Noise that wanders slowly (an AR(1) process with a correlation time
    /// of about 20 samples): long runs of like sign everywhere, and fewer
    /// than 1 % of `n` samples flagged.
    fn leaves_wandering_noise_alone(n: usize, seed: u64) {
        let mut rng = Rng::new(seed);
        let mut x = 0.0;
        let r: Vec<f64> = (0..n)
            .map(|_| {
                x = 0.95 * x + 0.312 * rng.normal();
                x
            })
            .collect();
        let sigma = crate::robust::mad_sigma(&r, 0.0);
        let mut flagged = vec![false; n];
        let newly = flag_runs(&r, &vec![1.0; n], sigma, &mut flagged);
        assert!(newly * 100 < n, "{newly} of {n} flagged");
    }

    #[test]
    fn leaves_a_smooth_misfit_below_its_own_spread() {
        // Noise-free residuals of a model that misses a slow wave: every run
        // is "significant", but none is offset by more than the spread.
        let n = 960;
        let r: Vec<f64> = (0..n)
            .map(|i| 0.01 * (i as f64 * std::f64::consts::TAU * 3.0 / n as f64).sin())
            .collect();
        let sigma = crate::robust::mad_sigma(&r, 1e-9);
        let mut flagged = vec![false; n];
        assert_eq!(flag_runs(&r, &vec![1.0; n], sigma, &mut flagged), 0);
    }
}
