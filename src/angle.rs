//! Angles on the circle: wrapping to a range and circular means.
//!
//! Headings are periodic, so every difference of two headings must be wrapped
//! before it is squared, averaged or compared; doing that in one place keeps
//! the 0/360 seam out of the rest of the code.

use std::f64::consts::PI;

/// Wraps degrees into `[0, 360)`. Any finite input is accepted.
pub fn wrap_360(deg: f64) -> f64 {
    // `+ 0.0` turns -0.0 into 0.0, which prints as "0".
    let r = deg.rem_euclid(360.0) + 0.0;
    // rem_euclid of a tiny negative number rounds up to exactly 360.0.
    if r >= 360.0 {
        0.0
    } else {
        r
    }
}

/// Wraps degrees into `[-180, 180)`.
pub fn wrap_180(deg: f64) -> f64 {
    wrap_360(deg + 180.0) - 180.0
}

/// Wraps radians into `[-pi, pi)`.
pub fn wrap_pi(rad: f64) -> f64 {
    let r = (rad + PI).rem_euclid(2.0 * PI);
    if r >= 2.0 * PI {
        -PI
    } else {
        r - PI
    }
}

/// The mean direction of `angles_deg` in `[0, 360)`, or `None` when the
/// directions cancel out (no mean direction exists).
pub fn circular_mean_deg(angles_deg: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (mut s, mut c) = (0.0, 0.0);
    for a in angles_deg {
        let (sa, ca) = a.to_radians().sin_cos();
        s += sa;
        c += ca;
    }
    // Not hypot: it would raise the glibc the library needs to 2.35.
    if (s * s + c * c).sqrt() < 1e-9 {
        None
    } else {
        Some(wrap_360(s.atan2(c).to_degrees()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_360_covers_negative_large_and_seam() {
        assert_eq!(wrap_360(0.0), 0.0);
        assert_eq!(wrap_360(360.0), 0.0);
        assert_eq!(wrap_360(-90.0), 270.0);
        assert_eq!(wrap_360(725.0), 5.0);
        assert_eq!(wrap_360(-1e-17), 0.0);
        assert!(wrap_360(-0.0).is_sign_positive());
        assert!((0.0..360.0).contains(&wrap_360(1e300)));
    }

    #[test]
    fn wrap_180_is_symmetric_range() {
        assert_eq!(wrap_180(180.0), -180.0);
        assert_eq!(wrap_180(190.0), -170.0);
        assert_eq!(wrap_180(-190.0), 170.0);
        assert!((wrap_pi(3.0 * PI) + PI).abs() < 1e-12);
    }

    #[test]
    fn circular_mean_crosses_seam() {
        let m = circular_mean_deg([350.0, 10.0]).unwrap();
        assert!(m.abs() < 1e-9 || (m - 360.0).abs() < 1e-9);
        assert!(circular_mean_deg([0.0, 180.0]).is_none());
    }
}
