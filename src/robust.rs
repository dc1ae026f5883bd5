//! Robust statistics for iteratively reweighted least squares.
//!
//! Disturbed samples (a magnet near the sensor, a passing truck) give
//! residuals far outside the noise. Tukey's biweight gives them zero weight,
//! so they stop pulling the fit; Huber's weight is the gentler first step
//! that gets a least-squares start close enough for Tukey to be safe.

/// Tukey's biweight tuning constant: 95 % efficiency on Gaussian noise.
pub const TUKEY_C: f64 = 4.685;
/// Huber's tuning constant: 95 % efficiency on Gaussian noise.
pub const HUBER_K: f64 = 1.345;
/// Consistency factor turning a median absolute deviation into a standard
/// deviation for Gaussian data.
pub const MAD_TO_SIGMA: f64 = 1.4826;

/// Median of `values` (reorders the slice). `NaN`-free input assumed; an
/// empty slice gives 0.
pub fn median(values: &mut [f64]) -> f64 {
    let n = values.len();
    if n == 0 {
        return 0.0;
    }
    values.sort_unstable_by(|a, b| a.total_cmp(b));
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// Robust standard deviation of residuals about zero: `1.4826 * median |r|`,
/// never below `floor`.
pub fn mad_sigma(residuals: &[f64], floor: f64) -> f64 {
    let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
    (MAD_TO_SIGMA * median(&mut abs)).max(floor)
}

/// Tukey biweight: `(1 - (r/c)^2)^2` inside `|r| < c`, zero outside.
pub fn tukey_weight(r: f64, c: f64) -> f64 {
    let u = r / c;
    if u.abs() >= 1.0 {
        0.0
    } else {
        let t = 1.0 - u * u;
        t * t
    }
}

/// Huber weight: 1 inside `|r| <= k`, `k/|r|` outside.
pub fn huber_weight(r: f64, k: f64) -> f64 {
    let a = r.abs();
    if a <= k {
        1.0
    } else {
        k / a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(huber_weight(0.5, 1.0), 1.0);
        assert_eq!(huber_weight(-4.0, 1.0), 0.25);
    }
}
