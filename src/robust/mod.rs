//! The robust toolbox: every stage that tells disturbed samples from clean
//! ones, each written once and shared by every model.
//!
//! Disturbed samples (a magnet near the sensor, a passing truck) give
//! residuals far outside the noise. This module holds the statistics
//! (median, MAD scale, Tukey's biweight, a running median round the
//! circle); beside it are the minimal-subset consensus that finds the clean
//! majority before any fit ([`consensus`]), the reweighting loop that
//! settles a fit's weights ([`reweight`]), the scan for disturbed stretches
//! ([`runs`]) and the checks for a changed magnetic signature: each
//! stretch of the window fitted on its own ([`change`], on the field or on
//! the compass's deviation card, [`deviation_change`]), and the newest
//! samples rejected across many headings ([`regime`]).

pub(crate) mod change;
pub(crate) mod consensus;
pub(crate) mod deviation_change;
pub(crate) mod regime;
pub(crate) mod reweight;
pub(crate) mod runs;

/// Tukey's biweight tuning constant: 95 % efficiency on Gaussian noise.
pub(crate) const TUKEY_C: f64 = 4.685;
/// Consistency factor turning a median absolute deviation into a standard
/// deviation for Gaussian data.
pub(crate) const MAD_TO_SIGMA: f64 = 1.4826;

/// Median of `values` (reorders the slice). `NaN`-free input assumed; an
/// empty slice gives 0.
pub(crate) fn median(values: &mut [f64]) -> f64 {
    let n = values.len();
    if n == 0 {
        return 0.0;
    }
    // Selection, not a sort: linear time on the large windows.
    let (below, mid, _) = values.select_nth_unstable_by(n / 2, f64::total_cmp);
    let upper = *mid;
    if n % 2 == 1 {
        upper
    } else {
        let lower = below.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lower + upper)
    }
}

/// Robust standard deviation of residuals about zero: `1.4826 * median |r|`,
/// never below `floor`.
pub(crate) fn mad_sigma(residuals: &[f64], floor: f64) -> f64 {
    let median = median_abs(residuals, |_| true).unwrap_or(0.0);
    (MAD_TO_SIGMA * median).max(floor)
}

/// [`mad_sigma`] of the samples still kept (`weights[i] > 0`). Over every
/// sample, a large disturbed fraction inflates the scale (by about two at
/// 40 %) and with it the rejection threshold; over the kept ones it stays
/// the noise's. Falls back to every sample when none is kept.
pub(crate) fn mad_sigma_kept(residuals: &[f64], weights: &[f64], floor: f64) -> f64 {
    assert_eq!(residuals.len(), weights.len());
    match median_abs(residuals, |i| weights[i] > 0.0) {
        Some(median) => (MAD_TO_SIGMA * median).max(floor),
        None => mad_sigma(residuals, floor),
    }
}

/// Buckets of [`smallest_abs`]: the top 16 bits of a non-negative double
/// (its exponent and 4 bits of mantissa), whose order is the values'.
const ORDER_BUCKETS: usize = 1 << 16;

/// [`median`] of `|values[i]|` over the `i` that `keep` accepts, `None`
/// if it accepts none: the same value, without a copy of every value
/// ([`smallest_abs`]).
pub(crate) fn median_abs(values: &[f64], keep: impl Fn(usize) -> bool) -> Option<f64> {
    let mut n = 0;
    // The middle ranks (0-based): one for an odd count, two for an even.
    let middle = |count: usize| {
        n = count;
        [count.saturating_sub(1) / 2, count / 2]
    };
    let [lower, upper] = smallest_abs(values.len(), |i| values[i], keep, middle)?;
    Some(if n % 2 == 1 {
        upper
    } else {
        0.5 * (lower + upper)
    })
}

/// The two smallest values of the ranks `ranks(count)` gives (0-based,
/// the first no larger, both below `count`, the number of indices `keep`
/// accepts) of `|value(i)|` over the `i < len` that `keep` accepts, as
/// sorting them by `f64::total_cmp` would place them; `None` if it accepts
/// none. Over many values without a copy of them: non-negative doubles
/// order as their bits do, so a histogram of the top bits finds the
/// buckets that hold the ranks, and only those buckets' values are copied
/// and sorted (a few percent of a window's residuals, where the copy of
/// all of them was 8 MB and most of a reweighting round's time in a window
/// of a million samples). `value` is called twice per index.
pub(crate) fn smallest_abs(
    len: usize,
    value: impl Fn(usize) -> f64,
    keep: impl Fn(usize) -> bool,
    ranks: impl FnOnce(usize) -> [usize; 2],
) -> Option<[f64; 2]> {
    if len < ORDER_BUCKETS / 4 {
        // Few values: copying them costs less than the histogram.
        let mut kept: Vec<f64> = (0..len)
            .filter(|&i| keep(i))
            .map(|i| value(i).abs())
            .collect();
        if kept.is_empty() {
            return None;
        }
        let ranks = ranks(kept.len());
        debug_assert!(ranks[0] <= ranks[1]);
        let (_, &mut upper, _) = kept.select_nth_unstable_by(ranks[1], f64::total_cmp);
        let (_, &mut lower, _) = kept.select_nth_unstable_by(ranks[0], f64::total_cmp);
        return Some([lower, upper]);
    }
    let bucket = |x: f64| (x.abs().to_bits() >> 48) as usize;
    // Four histograms, a value's by its index, so that runs of values in
    // one bucket do not wait on each other's counts; every value counted,
    // a rejected one as zero (no branch to mispredict).
    const WAYS: usize = 4;
    let mut count = vec![0u32; WAYS * ORDER_BUCKETS];
    let mut n = 0usize;
    for i in 0..len {
        let k = keep(i);
        count[(i % WAYS) * ORDER_BUCKETS + bucket(value(i))] += u32::from(k);
        n += usize::from(k);
    }
    if n == 0 {
        return None;
    }
    let ranks = ranks(n);
    debug_assert!(ranks[0] <= ranks[1] && ranks[1] < n);
    let mut below = 0usize;
    let (mut low, mut low_start) = (0, 0);
    let mut high = 0;
    for b in 0..ORDER_BUCKETS {
        let c: usize = (0..WAYS)
            .map(|w| count[w * ORDER_BUCKETS + b] as usize)
            .sum();
        if below <= ranks[0] && ranks[0] < below + c {
            (low, low_start) = (b, below);
        }
        if below <= ranks[1] && ranks[1] < below + c {
            high = b;
            break;
        }
        below += c;
    }
    let mut middle: Vec<f64> = (0..len)
        .filter(|&i| {
            let b = bucket(value(i));
            (b == low || b == high) && keep(i)
        })
        .map(|i| value(i).abs())
        .collect();
    middle.sort_unstable_by(f64::total_cmp);
    Some([middle[ranks[0] - low_start], middle[ranks[1] - low_start]])
}

/// Tukey biweight: `(1 - (r/c)^2)^2` inside `|r| < c`, zero outside.
pub(crate) fn tukey_weight(r: f64, c: f64) -> f64 {
    let u = r / c;
    if u.abs() >= 1.0 {
        0.0
    } else {
        let t = 1.0 - u * u;
        t * t
    }
}

/// A robust local level of `values` round the circle: the median of the
/// values whose angle lies within `half_width` (radians) of each of
/// `grid` evenly spaced angles, interpolated linearly to every sample.
/// Disturbed stretches shorter than half a window cannot move it, so it is a
/// safe start where least squares is dragged by many disturbances.
pub(crate) fn running_median(
    angles: &[f64],
    values: &[f64],
    half_width: f64,
    grid: usize,
) -> Vec<f64> {
    let tau = std::f64::consts::TAU;
    let mut level = vec![f64::NAN; grid];
    // The samples by the grid interval their angle falls in (a counting
    // sort), so that each grid point tests only the samples of the
    // intervals its window can reach, with the exact test below: the same
    // values, so the same median (an order statistic, whatever their
    // order). A window of any width, or an angle that is not finite,
    // falls back to testing every sample.
    let step = tau / grid as f64;
    let reach = (half_width / step).ceil() as usize + 1;
    let interval = |a: f64| ((a.rem_euclid(tau) / step) as usize).min(grid - 1);
    let bucketed = grid > 0
        && 2 * reach + 1 < grid
        && values.len() == angles.len()
        && angles.len() < u32::MAX as usize
        && angles.iter().all(|a| a.is_finite());
    let mut start = vec![0usize; grid + 1];
    let mut order = vec![];
    if bucketed {
        for &a in angles {
            start[interval(a) + 1] += 1;
        }
        for g in 0..grid {
            start[g + 1] += start[g];
        }
        let mut next = start.clone();
        order = vec![0u32; angles.len()];
        for (i, &a) in angles.iter().enumerate() {
            let b = interval(a);
            order[next[b]] = i as u32;
            next[b] += 1;
        }
    }
    let mut window = Vec::new();
    for (g, l) in level.iter_mut().enumerate() {
        let centre = tau * g as f64 / grid as f64;
        let inside = |a: f64| {
            let d = (a - centre + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI;
            d.abs() <= half_width
        };
        window.clear();
        if bucketed {
            for k in 0..2 * reach + 1 {
                let b = (g + grid + k - reach) % grid;
                for &i in &order[start[b]..start[b + 1]] {
                    let i = i as usize;
                    if inside(angles[i]) {
                        window.push(values[i]);
                    }
                }
            }
        } else {
            for (&a, &v) in angles.iter().zip(values) {
                if inside(a) {
                    window.push(v);
                }
            }
        }
        if !window.is_empty() {
            *l = median(&mut window);
        }
    }
    // Empty grid points take their nearest filled neighbour's level.
    if level.iter().all(|l| l.is_nan()) {
        return vec![0.0; angles.len()];
    }
    for g in 0..grid {
        if level[g].is_nan() {
            let mut k = 1;
            level[g] = loop {
                let (a, b) = (level[(g + k) % grid], level[(g + grid - k % grid) % grid]);
                if !a.is_nan() {
                    break a;
                }
                if !b.is_nan() {
                    break b;
                }
                k += 1;
            };
        }
    }
    angles
        .iter()
        .map(|&a| {
            let t = a.rem_euclid(tau) / tau * grid as f64;
            let i0 = (t.floor() as usize) % grid;
            let u = t - t.floor();
            (1.0 - u) * level[i0] + u * level[(i0 + 1) % grid]
        })
        .collect()
}

/// Half-width of the running-median window of [`local_spread`].
const SPREAD_HALF_WIDTH_DEG: f64 = 20.0;
/// Headings at which [`local_spread`] takes the running median (every 5 degrees).
const SPREAD_GRID: usize = 72;

/// Residuals of `values` about their running median round the circle
/// (`angles` in radians): a robust local level that disturbed stretches
/// shorter than its window cannot move, so it needs no model.
pub(crate) fn local_residuals(angles: &[f64], values: &[f64]) -> Vec<f64> {
    let level = running_median(
        angles,
        values,
        SPREAD_HALF_WIDTH_DEG.to_radians(),
        SPREAD_GRID,
    );
    values.iter().zip(&level).map(|(v, l)| v - l).collect()
}

/// A rough robust noise scale of `values` that needs no model: the MAD
/// scale of [`local_residuals`], at least `floor`.
pub(crate) fn local_spread(angles: &[f64], values: &[f64], floor: f64) -> f64 {
    mad_sigma(&local_residuals(angles, values), floor)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_median_ignores_a_short_disturbed_stretch() {
        let tau = std::f64::consts::TAU;
        let angles: Vec<f64> = (0..720).map(|i| i as f64 / 720.0 * tau).collect();
        let mut values: Vec<f64> = angles.iter().map(|a| 0.2 * a.sin()).collect();
        for v in values.iter_mut().skip(100).take(30) {
            *v += 1.0; // 15 degrees of disturbance inside a 40-degree window
        }
        let level = running_median(&angles, &values, 20f64.to_radians(), 72);
        for (i, (&a, &l)) in angles.iter().zip(&level).enumerate() {
            assert!((l - 0.2 * a.sin()).abs() < 0.05, "sample {i}: {l}");
        }
    }

    /// The bucketed median of absolute values is [`median`]'s to the bit:
    /// odd and even counts, ties, zeros of both signs, infinities, values
    /// of every scale, subsets, and none kept.
    #[test]
    fn median_abs_is_the_median_of_the_absolute_values() {
        let mut rng = crate::rng::Rng::new(21);
        for trial in 0..400 {
            let n = match trial % 5 {
                0 => rng.below(6) + 1,
                1 => rng.below(100) + 1,
                2 => 2000 + rng.below(3),
                3 => rng.below(40) + 1,
                _ => 20_001 + rng.below(2),
            };
            let values: Vec<f64> = (0..n)
                .map(|_| match (trial % 5, rng.below(12)) {
                    (3, _) => [0.0, -0.0, 1.5, -1.5, 2.0][rng.below(5)],
                    (_, 0) => 0.0,
                    (_, 1) => -0.0,
                    (_, 2) if trial % 7 == 0 => f64::INFINITY,
                    (_, 3) => 1e-3 * rng.normal(),
                    _ => rng.normal() * 10f64.powf(rng.range(-6.0, 3.0)),
                })
                .collect();
            let keep: Vec<bool> = (0..n).map(|_| trial % 2 == 0 || rng.below(3) > 0).collect();
            let mut kept: Vec<f64> = values
                .iter()
                .zip(&keep)
                .filter(|(_, &k)| k)
                .map(|(x, _)| x.abs())
                .collect();
            let got = median_abs(&values, |i| keep[i]);
            if kept.is_empty() {
                assert_eq!(got, None);
            } else {
                assert_eq!(
                    got.unwrap().to_bits(),
                    median(&mut kept).to_bits(),
                    "trial {trial}"
                );
            }
        }
        assert_eq!(median_abs(&[], |_| true), None);
        assert_eq!(median_abs(&[1.0, 2.0], |_| false), None);
    }

    #[test]
    fn median_and_mad() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        let r = [1.0, -1.0, 1.0, -1.0, 100.0];
        assert!((mad_sigma(&r, 0.0) - MAD_TO_SIGMA).abs() < 1e-12);
        assert_eq!(mad_sigma(&[0.0; 4], 0.5), 0.5);
    }

    #[test]
    fn weights_have_their_shape() {
        assert_eq!(tukey_weight(0.0, 1.0), 1.0);
        assert_eq!(tukey_weight(1.0, 1.0), 0.0);
        assert!((tukey_weight(0.5, 1.0) - 0.5625).abs() < 1e-12);
    }
}
