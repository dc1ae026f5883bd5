//! A change of the vehicle's magnetic signature during the samples.
//!
//! Equipment moved near the compass, cargo loaded, a magnet attached: from
//! then on every sample follows another deviation curve. If the older
//! samples are the majority, training keeps them and rejects the newer ones
//! as disturbed, and the model is wrong for the vehicle as it is now. A
//! passing disturbance covers the headings the vehicle turned through while
//! it lasted; a new signature stays, so the newest samples are rejected
//! across a wide range of headings. That is what this looks for.

use crate::coverage::largest_gap_deg;

/// Share of the newest samples that must be rejected.
const REJECTED_SHARE: f64 = 0.8;
/// Heading range (degrees) the rejected newest samples must span: wider
/// than a passing disturbance while turning.
const MIN_SPAN_DEG: f64 = 90.0;
/// Share of the window the newest rejected samples must make up at least.
const MIN_WINDOW_SHARE: f64 = 0.05;

/// The newest samples the training rejected, if they look like a new
/// magnetic signature rather than a passing disturbance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RecentChange {
    /// Index (oldest first) of the first sample of the newest stretch.
    pub(crate) since: usize,
    /// Samples in the stretch.
    pub(crate) count: usize,
    /// Reference headings the stretch's rejected samples span, degrees.
    pub(crate) span_deg: f64,
}

/// The longest stretch of newest samples of which at least 80 % were
/// rejected, starting at a rejected sample, if it spans `MIN_SPAN_DEG` of
/// reference heading and 5 % of the window. `rejected` and `reference_deg`
/// are in window order, oldest first.
pub(crate) fn recent_change(rejected: &[bool], reference_deg: &[f64]) -> Option<RecentChange> {
    let n = rejected.len();
    let mut count_rejected = 0usize;
    let mut since = None;
    for k in (0..n).rev() {
        count_rejected += rejected[k] as usize;
        if rejected[k] && count_rejected as f64 >= REJECTED_SHARE * (n - k) as f64 {
            since = Some(k);
        }
    }
    let since = since?;
    let count = n - since;
    if (count as f64) < MIN_WINDOW_SHARE * n as f64 {
        return None;
    }
    let headings: Vec<f64> = (since..n)
        .filter(|&i| rejected[i])
        .map(|i| reference_deg[i])
        .collect();
    let span_deg = 360.0 - largest_gap_deg(headings.iter().copied());
    (span_deg >= MIN_SPAN_DEG).then_some(RecentChange {
        since,
        count,
        span_deg,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn turn(n: usize) -> Vec<f64> {
        (0..n).map(|i| i as f64 * 360.0 / n as f64).collect()
    }

    #[test]
    fn a_rejected_last_turn_is_a_change() {
        let mut reference = turn(600);
        reference.extend(turn(400));
        let mut rejected = vec![false; 1000];
        for (i, r) in rejected.iter_mut().enumerate().skip(600) {
            *r = i % 10 != 0; // 90 % rejected, some agree by chance
        }
        let c = recent_change(&rejected, &reference).unwrap();
        assert_eq!(c.since, 601);
        assert_eq!(c.count, 399);
        assert!(c.span_deg > 350.0, "{c:?}");
    }

    #[test]
    fn a_passing_disturbance_is_not() {
        let reference = turn(1000);
        // Rejected stretches in the middle and at the very end, each over
        // less than 90 degrees.
        let mut rejected = vec![false; 1000];
        for i in (300..350).chain(900..1000) {
            rejected[i] = true;
        }
        assert_eq!(recent_change(&rejected, &reference), None);
        // The newest samples all kept: nothing to report.
        assert_eq!(recent_change(&vec![false; 1000], &reference), None);
        // A wide stretch that is too short a share of the window.
        let mut few = vec![false; 1000];
        let mut spread = reference.clone();
        for i in 980..1000 {
            few[i] = true;
            spread[i] = (i - 980) as f64 * 18.0;
        }
        assert_eq!(recent_change(&few, &spread), None);
    }
}
