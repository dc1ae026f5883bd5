//! Eq. (1) and (2) against a known 3-D field rotated through heading, pitch
//! and roll (z down), the way a tilted vehicle sees it.

use magcal::compass_heading;

/// Body-frame field for an Earth field `(north, east, down)` seen from a
/// vehicle at heading `psi`, pitch `theta`, roll `phi` (ZYX Euler, degrees):
/// `m = Rx(phi)^T Ry(theta)^T Rz(psi)^T n`.
fn body_field(n: [f64; 3], psi: f64, theta: f64, phi: f64) -> [f64; 3] {
    let (sp, cp) = psi.to_radians().sin_cos();
    let (st, ct) = theta.to_radians().sin_cos();
    let (sr, cr) = phi.to_radians().sin_cos();
    // Rz^T
    let a = [cp * n[0] + sp * n[1], -sp * n[0] + cp * n[1], n[2]];
    // Ry^T
    let b = [ct * a[0] - st * a[2], a[1], st * a[0] + ct * a[2]];
    // Rx^T
    [b[0], cr * b[1] + sr * b[2], -sr * b[1] + cr * b[2]]
}

#[test]
fn tilted_field_gives_the_heading_back() {
    // Calgary-like field: 15 uT horizontal, 52 uT down, and a southern one (up).
    for earth in [[15.0, 0.0, 52.0], [22.0, 0.0, -30.0]] {
        for psi in (0..360).step_by(15) {
            for theta in [-60.0, -25.0, 0.0, 10.0, 45.0, 80.0] {
                for phi in [-150.0, -45.0, -5.0, 0.0, 30.0, 90.0, 170.0] {
                    let m = body_field(earth, psi as f64, theta, phi);
                    let h = compass_heading(m, phi, theta).unwrap();
                    let err = (h - psi as f64 + 540.0).rem_euclid(360.0) - 180.0;
                    assert!(
                        err.abs() < 1e-9,
                        "psi {psi} theta {theta} phi {phi}: got {h}"
                    );
                }
            }
        }
    }
}

#[test]
fn printed_eq1_signs_fail_with_z_down() {
    // The paper's printed eq. (1) (opposite signs on Mz) matches a z-up sensor:
    // with z down and a vertical field it gets tilted headings wrong, which is
    // why magcal uses the z-down signs.
    let earth = [15.0, 0.0, 52.0];
    let (psi, theta, phi) = (40.0f64, 20.0f64, -15.0f64);
    let m = body_field(earth, psi, theta, phi);
    let (st, ct) = theta.to_radians().sin_cos();
    let (sr, cr) = phi.to_radians().sin_cos();
    let xh = m[0] * ct + m[1] * st * sr - m[2] * cr * st;
    let yh = m[1] * cr + m[2] * sr;
    let printed = (-yh).atan2(xh).to_degrees().rem_euclid(360.0);
    assert!((printed - psi).abs() > 5.0);
    assert!((compass_heading(m, phi, theta).unwrap() - psi).abs() < 1e-9);
}
