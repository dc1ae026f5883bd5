//! Heading coverage: is there enough of the circle to calibrate?
//!
//! A network can only bridge short stretches of headings it has not seen,
//! and a compass whose hard iron outweighs the Earth's horizontal field does
//! not turn once when the vehicle does (its heading covers only part of the
//! circle, and one compass heading belongs to two true headings). Both are
//! detected here, before any training, with a reason a user can act on.

use crate::angle::{circular_mean_deg, wrap_180, wrap_360};

/// Width of one coverage bin, degrees.
pub const BIN_WIDTH_DEG: f64 = 10.0;
/// Number of coverage bins round the circle.
pub const BIN_COUNT: usize = 36;

/// Largest gap, in degrees, between neighbouring headings round the circle
/// (360 for no heading, 360 minus nothing for one).
pub fn largest_gap_deg(headings_deg: impl IntoIterator<Item = f64>) -> f64 {
    let mut h: Vec<f64> = headings_deg.into_iter().map(wrap_360).collect();
    if h.is_empty() {
        return 360.0;
    }
    h.sort_unstable_by(|a, b| a.total_cmp(b));
    let mut gap = 360.0 - h[h.len() - 1] + h[0];
    for w in h.windows(2) {
        gap = gap.max(w[1] - w[0]);
    }
    gap
}

/// Bin index of a heading.
pub fn bin_of(heading_deg: f64) -> usize {
    ((wrap_360(heading_deg) / BIN_WIDTH_DEG) as usize).min(BIN_COUNT - 1)
}

/// Sample count per 10-degree bin, bin 0 covering `[0, 10)`.
pub fn histogram(headings_deg: impl IntoIterator<Item = f64>) -> [u32; BIN_COUNT] {
    let mut bins = [0u32; BIN_COUNT];
    for h in headings_deg {
        bins[bin_of(h)] = bins[bin_of(h)].saturating_add(1);
    }
    bins
}

/// Lists empty bins as ranges for a message, e.g. `"90-120, 270-280"`.
pub fn describe_empty_bins(bins: &[u32; BIN_COUNT]) -> String {
    let mut ranges = vec![];
    let mut k = 0;
    while k < BIN_COUNT {
        if bins[k] == 0 {
            let start = k;
            while k < BIN_COUNT && bins[k] == 0 {
                k += 1;
            }
            ranges.push(format!(
                "{}-{}",
                start as f64 * BIN_WIDTH_DEG,
                k as f64 * BIN_WIDTH_DEG
            ));
        } else {
            k += 1;
        }
    }
    ranges.join(", ")
}

/// How many times the compass heading turns while the reference heading
/// turns once: +1 for a usable compass, 0 when hard iron dominates, -1 for a
/// mirrored axis. Bins the samples by reference heading and adds up the
/// wrapped steps of the per-bin mean compass heading.
pub fn winding(samples: impl IntoIterator<Item = (f64, f64)>) -> i64 {
    let mut by_bin: Vec<Vec<f64>> = vec![vec![]; BIN_COUNT];
    for (compass, reference) in samples {
        by_bin[bin_of(reference)].push(compass);
    }
    let means: Vec<f64> = by_bin
        .into_iter()
        .filter_map(|b| circular_mean_deg(b.iter().copied()))
        .collect();
    if means.len() < 2 {
        return 0;
    }
    let mut total = 0.0;
    for k in 0..means.len() {
        total += wrap_180(means[(k + 1) % means.len()] - means[k]);
    }
    (total / 360.0).round() as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_include_the_seam() {
        assert_eq!(largest_gap_deg([]), 360.0);
        assert_eq!(largest_gap_deg([10.0, 20.0, 350.0]), 330.0);
        assert!((largest_gap_deg([350.0, 10.0, 100.0, 200.0, 280.0]) - 100.0).abs() < 1e-12);
        assert!((largest_gap_deg([355.0, 5.0, 120.0, 230.0]) - 125.0).abs() < 1e-12);
    }

    #[test]
    fn histogram_and_empty_bins() {
        let h = histogram([0.0, 5.0, 359.9, 360.0, -5.0, 95.0]);
        assert_eq!(h[0], 3);
        assert_eq!(h[35], 2);
        assert_eq!(h[9], 1);
        let desc = describe_empty_bins(&h);
        assert!(desc.starts_with("10-90, 100-350"), "{desc}");
    }

    #[test]
    fn winding_tells_normal_mirrored_and_dominated() {
        let normal = (0..360).map(|d| (wrap_360(d as f64 + 30.0), d as f64));
        assert_eq!(winding(normal), 1);
        let mirrored = (0..360).map(|d| (wrap_360(-(d as f64)), d as f64));
        assert_eq!(winding(mirrored), -1);
        // Hard iron twice the Earth field: the compass swings +-30 degrees.
        let dominated = (0..360).map(|d| {
            let t = (d as f64).to_radians();
            let (x, y) = (2.0 + t.cos(), -t.sin());
            (wrap_360((-y).atan2(x).to_degrees()), d as f64)
        });
        assert_eq!(winding(dominated), 0);
    }
}
