//! The field's shape alone: the ellipse or ellipsoid that the readings of
//! one sensor trace as the vehicle turns, fitted without any reference
//! heading (as ArduPilot, PX4 and MotionCal calibrate), and turned into a
//! field model of magnetic heading.
//!
//! With hard iron `b` and soft iron, the body-frame readings `m` of a
//! constant Earth field lie on an ellipsoid `(m - b)^T A (m - b) = 1`; a
//! vehicle that stays level traces the ellipse of the levelled field. An
//! algebraic least-squares fit of the quadric, on readings centred and
//! scaled first (so the origin of the fit lies inside the curve and the
//! normalisation `= 1` is safe), gives the centre and `A`; its symmetric
//! square root `A^(1/2)` maps the readings onto the unit circle or sphere.
//!
//! The shape leaves the soft iron's rotation part unknown. In the levelled
//! plane that is a constant heading offset (one offset against a reference,
//! or the declination, fixes it). In 3-D, a rotation about a horizontal
//! axis would bend the heading with the attitude; the readings fix it
//! through the dip: the calibrated field's vertical component, levelled
//! with each reading's own tilt, is the same at every attitude
//! ([`ShapeFit::refine_dip`]). What is left is a rotation about the
//! vertical, again one heading offset.

use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, SymmetricEigen, Vector2, Vector3};

use super::{tilt_terms, BodyFieldModel, LevelledFieldModel, SensorField};
use crate::samples::FieldReading;

/// A fitted shape: the map `v = W (x - centre)` of a reading `x` onto the
/// unit circle (levelled field, 2-D) or sphere (body-frame field, 3-D).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ShapeFit {
    /// The levelled field's ellipse: `x = (levelled x, levelled y)`.
    Ellipse {
        /// `W`, 2x2 row-major.
        w: [f64; 4],
        /// The ellipse's centre, the levelled hard iron.
        centre: [f64; 2],
        /// How the tilt moves the centre, 2x2 row-major, columns pitch and
        /// roll (the levelled model's tilt terms; zero unless
        /// [`ShapeFit::refine_tilt`] fitted them).
        k: [f64; 4],
    },
    /// The body-frame field's ellipsoid: `x = mag`.
    Ellipsoid {
        /// `W`, 3x3 row-major.
        w: [f64; 9],
        /// The ellipsoid's centre, the hard iron.
        centre: [f64; 3],
    },
}

/// Readings a 2-D fit needs at least (5 coefficients).
pub(crate) const ELLIPSE_MIN: usize = 5;
/// Readings a 3-D fit needs at least (9 coefficients).
pub(crate) const ELLIPSOID_MIN: usize = 9;

impl ShapeFit {
    /// The weighted ellipse of the levelled fields of `readings`; `None`
    /// when the readings do not fix one (too few, collinear, or a conic
    /// that is no ellipse).
    pub(crate) fn ellipse<'a>(
        readings: impl Iterator<Item = (&'a FieldReading, f64)> + Clone,
    ) -> Option<ShapeFit> {
        let points = readings.map(|(r, w)| (Vector2::new(r.levelled.x, r.levelled.y), w));
        let (mean, scale) = centre_and_scale(points.clone())?;
        let mut normal = SMatrix::<f64, 5, 5>::zeros();
        let mut rhs = SVector::<f64, 5>::zeros();
        for (p, w) in points {
            if w <= 0.0 {
                continue;
            }
            let z = (p - mean) / scale;
            let a = SVector::<f64, 5>::from([z.x * z.x, z.x * z.y, z.y * z.y, z.x, z.y]);
            normal.syger(w, &a, &a, 1.0);
            rhs.axpy(w, &a, 1.0);
        }
        let t = solve(normal, rhs)?;
        let a = Matrix2::new(t[0], t[1] / 2.0, t[1] / 2.0, t[2]);
        let g = Vector2::new(t[3], t[4]);
        let z0 = -(a.try_inverse()? * g) / 2.0;
        let k = 1.0 + (z0.transpose() * a * z0)[0];
        let root = sqrt_positive(a / k)?;
        let w = root / scale;
        let centre = mean + z0 * scale;
        Some(ShapeFit::Ellipse {
            w: [w[(0, 0)], w[(0, 1)], w[(1, 0)], w[(1, 1)]],
            centre: [centre.x, centre.y],
            k: [0.0; 4],
        })
    }

    /// The weighted ellipsoid of the body-frame readings; `None` when the
    /// readings do not fix one.
    pub(crate) fn ellipsoid<'a>(
        readings: impl Iterator<Item = (&'a FieldReading, f64)> + Clone,
    ) -> Option<ShapeFit> {
        let points = readings.map(|(r, w)| (Vector3::from(r.mag), w));
        let (mean, scale) = centre_and_scale(points.clone())?;
        let mut normal = SMatrix::<f64, 9, 9>::zeros();
        let mut rhs = SVector::<f64, 9>::zeros();
        for (p, w) in points {
            if w <= 0.0 {
                continue;
            }
            let z = (p - mean) / scale;
            let a = SVector::<f64, 9>::from([
                z.x * z.x,
                z.y * z.y,
                z.z * z.z,
                2.0 * z.x * z.y,
                2.0 * z.x * z.z,
                2.0 * z.y * z.z,
                2.0 * z.x,
                2.0 * z.y,
                2.0 * z.z,
            ]);
            normal.syger(w, &a, &a, 1.0);
            rhs.axpy(w, &a, 1.0);
        }
        let t = solve(normal, rhs)?;
        let a = Matrix3::new(t[0], t[3], t[4], t[3], t[1], t[5], t[4], t[5], t[2]);
        let g = Vector3::new(t[6], t[7], t[8]);
        let z0 = -(a.try_inverse()? * g);
        let k = 1.0 + (z0.transpose() * a * z0)[0];
        let root = sqrt_positive(a / k)?;
        let w = root / scale;
        let centre = mean + z0 * scale;
        let mut out = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                out[3 * r + c] = w[(r, c)];
            }
        }
        Some(ShapeFit::Ellipsoid {
            w: out,
            centre: [centre.x, centre.y, centre.z],
        })
    }

    /// The reading mapped onto the unit circle or sphere (padded with 0 in
    /// 2-D).
    #[inline]
    pub(crate) fn unit(&self, r: &FieldReading) -> [f64; 3] {
        match self {
            ShapeFit::Ellipse { w, centre, k } => {
                let t = tilt_terms(r.roll_deg, r.pitch_deg);
                let dx = r.levelled.x - centre[0] - k[0] * t[0] - k[1] * t[1];
                let dy = r.levelled.y - centre[1] - k[2] * t[0] - k[3] * t[1];
                [w[0] * dx + w[1] * dy, w[2] * dx + w[3] * dy, 0.0]
            }
            ShapeFit::Ellipsoid { w, centre } => {
                let d = [
                    r.mag[0] - centre[0],
                    r.mag[1] - centre[1],
                    r.mag[2] - centre[2],
                ];
                [
                    w[0] * d[0] + w[1] * d[1] + w[2] * d[2],
                    w[3] * d[0] + w[4] * d[1] + w[5] * d[2],
                    w[6] * d[0] + w[7] * d[1] + w[8] * d[2],
                ]
            }
        }
    }

    /// How far a reading lies off the fitted shape, relative to the field's
    /// strength: `|v| - 1`. A relative field error moves a heading by at
    /// most that many radians, so it weighs like a heading residual.
    #[inline]
    pub(crate) fn residual(&self, r: &FieldReading) -> f64 {
        let v = self.unit(r);
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - 1.0
    }

    /// 3-D only: rotates `W` so that the calibrated field's levelled
    /// vertical component is the same at every attitude (the dip), by
    /// Gauss-Newton on the small rotation; returns that component (the sine
    /// of the dip). A rotation about the vertical is not observable from
    /// the dip; a slight ridge keeps it at zero. Where the attitude hardly
    /// varies, nothing is observable and the ridge keeps `W`.
    pub(crate) fn refine_dip<'a>(
        &mut self,
        readings: impl Iterator<Item = (&'a FieldReading, f64)> + Clone,
    ) -> f64 {
        let mut vertical = 0.0;
        for _ in 0..4 {
            let mut normal = SMatrix::<f64, 4, 4>::zeros();
            let mut rhs = SVector::<f64, 4>::zeros();
            let mut total = 0.0;
            for (r, weight) in readings.clone() {
                if weight <= 0.0 {
                    continue;
                }
                let v = Vector3::from(self.unit(r));
                let g = down(r);
                // vertical(v + omega x v) = g.v + omega.(v x g) = n_z
                let vg = v.cross(&g);
                let a = SVector::<f64, 4>::from([vg.x, vg.y, vg.z, -1.0]);
                normal.syger(weight, &a, &a, 1.0);
                rhs.axpy(-weight * g.dot(&v), &a, 1.0);
                total += weight;
            }
            if total <= 0.0 {
                return vertical;
            }
            for k in 0..3 {
                normal[(k, k)] += 1e-6 * total;
            }
            let Some(x) = solve(normal, rhs) else {
                return vertical;
            };
            vertical = x[3];
            let omega = Vector3::new(x[0], x[1], x[2]);
            let q = nalgebra::Rotation3::new(omega).into_inner();
            if let ShapeFit::Ellipsoid { w, .. } = self {
                let m = Matrix3::from_row_slice(w.as_slice());
                let rotated = q * m;
                for r in 0..3 {
                    for c in 0..3 {
                        w[3 * r + c] = rotated[(r, c)];
                    }
                }
            }
            if omega.norm() < 1e-10 {
                break;
            }
        }
        vertical
    }

    /// 3-D only, after [`ShapeFit::refine_dip`]: refines `W`, the centre
    /// and the vertical component together by Gauss-Newton on both
    /// conditions per reading, `|v| = 1` and `vertical(v) = n_z`. An
    /// algebraic ellipsoid fit on the band of the sphere that a boat's
    /// rolling covers is poorly conditioned and biased by noise; the dip
    /// condition pins the directions the band leaves loose. Returns the
    /// refined vertical component; keeps the fit where a step fails.
    pub(crate) fn refine_joint<'a>(
        &mut self,
        readings: impl Iterator<Item = (&'a FieldReading, f64)> + Clone,
        mut vertical: f64,
    ) -> f64 {
        let ShapeFit::Ellipsoid { w, centre } = self else {
            return vertical;
        };
        // Unknowns: W (9, row-major), centre (3), n_z.
        let mut lambda = 1e-6;
        let cost = |w: &[f64; 9], b: &[f64; 3], nz: f64| -> f64 {
            readings
                .clone()
                .filter(|(_, weight)| *weight > 0.0)
                .map(|(r, weight)| {
                    let (v, _) = map(w, b, r);
                    let g = down(r);
                    weight * ((v.norm() - 1.0).powi(2) + (g.dot(&v) - nz).powi(2))
                })
                .sum()
        };
        let mut current = cost(w, centre, vertical);
        for _ in 0..20 {
            let mut normal = SMatrix::<f64, 13, 13>::zeros();
            let mut rhs = SVector::<f64, 13>::zeros();
            for (r, weight) in readings.clone() {
                if weight <= 0.0 {
                    continue;
                }
                let (v, d) = map(w, centre, r);
                let g = down(r);
                let norm = v.norm().max(f64::MIN_POSITIVE);
                let u = v / norm;
                let wm = Matrix3::from_row_slice(w.as_slice());
                for (dir, residual, dn) in [(u, norm - 1.0, 0.0), (g, g.dot(&v) - vertical, -1.0)] {
                    let mut a = SVector::<f64, 13>::zeros();
                    for j in 0..3 {
                        for k in 0..3 {
                            a[3 * j + k] = dir[j] * d[k];
                        }
                    }
                    let db = -(wm.transpose() * dir);
                    a[9] = db.x;
                    a[10] = db.y;
                    a[11] = db.z;
                    a[12] = dn;
                    normal.syger(weight, &a, &a, 1.0);
                    rhs.axpy(-weight * residual, &a, 1.0);
                }
            }
            let mut improved = false;
            while lambda < 1e6 {
                let mut damped = normal;
                for k in 0..13 {
                    damped[(k, k)] += lambda * (normal[(k, k)] + 1e-12);
                }
                let Some(step) = damped.cholesky().map(|c| c.solve(&rhs)) else {
                    lambda *= 10.0;
                    continue;
                };
                let mut w2 = *w;
                let mut b2 = *centre;
                for k in 0..9 {
                    w2[k] += step[k];
                }
                for k in 0..3 {
                    b2[k] += step[9 + k];
                }
                let nz2 = vertical + step[12];
                let c2 = cost(&w2, &b2, nz2);
                if c2.is_finite() && c2 <= current {
                    let small =
                        step.norm() < 1e-12 * (1.0 + w.iter().map(|x| x.abs()).sum::<f64>());
                    *w = w2;
                    *centre = b2;
                    vertical = nz2;
                    current = c2;
                    lambda = (lambda / 10.0).max(1e-9);
                    improved = !small;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        vertical
    }

    /// 2-D only: fits the tilt terms (the columns `tilt` selects) with the
    /// ellipse, by Gauss-Newton on `|W (m - c - K t)| = 1`. A car tilting
    /// by a few degrees moves its levelled field by the vertical field and
    /// the vertical hard iron times the tilt's sine, which an ellipse alone
    /// takes for noise (about 2 degrees on a car with 3 degrees of tilt);
    /// the magnitude sees the radial part of that shift at each heading,
    /// so round the circle it fixes `K`.
    pub(crate) fn refine_tilt<'a>(
        &mut self,
        readings: impl Iterator<Item = (&'a FieldReading, f64)> + Clone,
        tilt: [bool; 2],
    ) {
        let ShapeFit::Ellipse { .. } = self else {
            return;
        };
        if !tilt.iter().any(|&t| t) {
            return;
        }
        // Unknowns: W (4, row-major), centre (2), K (4, row-major).
        let cost = |shape: &ShapeFit| -> f64 {
            readings
                .clone()
                .filter(|(_, weight)| *weight > 0.0)
                .map(|(r, weight)| weight * shape.residual(r).powi(2))
                .sum()
        };
        let mut current = cost(self);
        let mut lambda = 1e-6;
        for _ in 0..20 {
            let ShapeFit::Ellipse { w, .. } = *self else {
                return;
            };
            let mut normal = SMatrix::<f64, 10, 10>::zeros();
            let mut rhs = SVector::<f64, 10>::zeros();
            for (r, weight) in readings.clone() {
                if weight <= 0.0 {
                    continue;
                }
                let ShapeFit::Ellipse { centre, k, .. } = *self else {
                    return;
                };
                let t = tilt_terms(r.roll_deg, r.pitch_deg);
                let d = [
                    r.levelled.x - centre[0] - k[0] * t[0] - k[1] * t[1],
                    r.levelled.y - centre[1] - k[2] * t[0] - k[3] * t[1],
                ];
                let v = [w[0] * d[0] + w[1] * d[1], w[2] * d[0] + w[3] * d[1]];
                let norm = (v[0] * v[0] + v[1] * v[1]).sqrt().max(f64::MIN_POSITIVE);
                let u = [v[0] / norm, v[1] / norm];
                // W^T u: how the residual moves with the centre.
                let wu = [w[0] * u[0] + w[2] * u[1], w[1] * u[0] + w[3] * u[1]];
                let mut a = SVector::<f64, 10>::zeros();
                a[0] = u[0] * d[0];
                a[1] = u[0] * d[1];
                a[2] = u[1] * d[0];
                a[3] = u[1] * d[1];
                a[4] = -wu[0];
                a[5] = -wu[1];
                for j in 0..2 {
                    for l in 0..2 {
                        a[6 + 2 * j + l] = if tilt[l] { -wu[j] * t[l] } else { 0.0 };
                    }
                }
                normal.syger(weight, &a, &a, 1.0);
                rhs.axpy(-weight * (norm - 1.0), &a, 1.0);
            }
            // Unobserved columns stay zero.
            for j in 0..2 {
                for l in 0..2 {
                    if !tilt[l] {
                        normal[(6 + 2 * j + l, 6 + 2 * j + l)] = 1.0;
                    }
                }
            }
            let mut improved = false;
            while lambda < 1e6 {
                let mut damped = normal;
                for i in 0..10 {
                    damped[(i, i)] += lambda * (normal[(i, i)] + 1e-12);
                }
                let Some(step) = damped.cholesky().map(|c| c.solve(&rhs)) else {
                    lambda *= 10.0;
                    continue;
                };
                let mut next = *self;
                if let ShapeFit::Ellipse { w, centre, k } = &mut next {
                    for i in 0..4 {
                        w[i] += step[i];
                        k[i] += step[6 + i];
                    }
                    centre[0] += step[4];
                    centre[1] += step[5];
                }
                let c = cost(&next);
                if c.is_finite() && c <= current {
                    improved = c < current * (1.0 - 1e-12);
                    *self = next;
                    current = c;
                    lambda = (lambda / 10.0).max(1e-9);
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
    }

    /// The field model whose heading is the magnetic heading plus
    /// `offset_rad` (declination and mounting yaw, where a reference fixed
    /// them), `vertical` the calibrated field's vertical component
    /// ([`ShapeFit::refine_dip`]; unused in 2-D).
    pub(crate) fn field_model(&self, offset_rad: f64, vertical: f64) -> Option<SensorField> {
        let (s, c) = offset_rad.sin_cos();
        let model = match self {
            ShapeFit::Ellipse { w, centre, k } => {
                // The levelled model's heading is arg(P^-1 (m - q)); an
                // ideal sensor reads (cos psi, -sin psi), so P^-1 =
                // R(offset) diag(1, -1) W.
                let wm = Matrix2::new(w[0], w[1], w[2], w[3]);
                let p_inv = Matrix2::new(c, -s, s, c) * Matrix2::new(1.0, 0.0, 0.0, -1.0) * wm;
                let p = p_inv.try_inverse()?;
                SensorField::Levelled(LevelledFieldModel {
                    p: [p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]],
                    q: *centre,
                    k: *k,
                })
            }
            ShapeFit::Ellipsoid { w, centre } => {
                // The body model computes W' m / scale - c, levelled,
                // against the field direction n: W' = W scale, c = W b.
                let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
                let scale = 3f64.sqrt() / norm.max(f64::MIN_POSITIVE);
                let cw = [
                    w[0] * centre[0] + w[1] * centre[1] + w[2] * centre[2],
                    w[3] * centre[0] + w[4] * centre[1] + w[5] * centre[2],
                    w[6] * centre[0] + w[7] * centre[1] + w[8] * centre[2],
                ];
                let horizontal = (1.0 - vertical * vertical).max(0.0).sqrt().max(1e-6);
                SensorField::Body(BodyFieldModel {
                    w: w.map(|x| x * scale),
                    c: cw,
                    n: [horizontal * c, horizontal * s, vertical],
                    scale,
                })
            }
        };
        model.validate().ok().map(|_| model)
    }
}

/// A reading's calibrated field `v = W (m - b)` and `m - b`.
fn map(w: &[f64; 9], b: &[f64; 3], r: &FieldReading) -> (Vector3<f64>, Vector3<f64>) {
    let d = Vector3::new(r.mag[0] - b[0], r.mag[1] - b[1], r.mag[2] - b[2]);
    (Matrix3::from_row_slice(w.as_slice()) * d, d)
}

/// The body-frame direction of gravity (down) for a reading's tilt: the
/// row of the levelling rotation that gives the vertical component.
fn down(r: &FieldReading) -> Vector3<f64> {
    let (sr, cr) = r.roll_deg.to_radians().sin_cos();
    let (sp, cp) = r.pitch_deg.to_radians().sin_cos();
    Vector3::new(-sp, cp * sr, cp * cr)
}

/// The weighted mean of the points and their RMS distance from it; `None`
/// without weight or spread.
fn centre_and_scale<const D: usize>(
    points: impl Iterator<Item = (SVector<f64, D>, f64)> + Clone,
) -> Option<(SVector<f64, D>, f64)> {
    let mut mean = SVector::<f64, D>::zeros();
    let mut total = 0.0;
    for (p, w) in points.clone() {
        if w > 0.0 {
            mean += p * w;
            total += w;
        }
    }
    if total.is_nan() || total <= 0.0 {
        return None;
    }
    mean /= total;
    let spread: f64 = points
        .filter(|(_, w)| *w > 0.0)
        .map(|(p, w)| w * (p - mean).norm_squared())
        .sum::<f64>()
        / total;
    let scale = spread.sqrt();
    (scale.is_finite() && scale > 0.0).then_some((mean, scale))
}

/// Solves the normal equations (Cholesky, with a relative ridge of 1e-12
/// for conditioning); `None` when singular or not finite.
fn solve<const N: usize>(
    mut normal: SMatrix<f64, N, N>,
    rhs: SVector<f64, N>,
) -> Option<SVector<f64, N>> {
    let scale = normal.trace().max(f64::MIN_POSITIVE) / N as f64;
    for k in 0..N {
        normal[(k, k)] += 1e-12 * scale;
    }
    let x = normal.cholesky()?.solve(&rhs);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// The symmetric square root of a symmetric positive definite matrix;
/// `None` when it is not positive definite (the conic is no ellipse).
fn sqrt_positive<const D: usize>(m: SMatrix<f64, D, D>) -> Option<SMatrix<f64, D, D>> {
    let eig = SymmetricEigen::new(nalgebra::DMatrix::from_column_slice(D, D, m.as_slice()));
    let largest = eig.eigenvalues.max();
    if !(largest.is_finite() && eig.eigenvalues.min() > 1e-9 * largest) {
        return None;
    }
    let roots = eig.eigenvalues.map(f64::sqrt);
    let root =
        &eig.eigenvectors * nalgebra::DMatrix::from_diagonal(&roots) * eig.eigenvectors.transpose();
    Some(SMatrix::from_column_slice(root.as_slice()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angle::{wrap_180, wrap_pi};
    use crate::heading::level;
    use crate::sim::{vehicle_draw, VehicleConfig, VehicleSample};

    fn reading(x: &VehicleSample) -> FieldReading {
        FieldReading {
            mag: x.mag,
            roll_deg: x.roll_deg,
            pitch_deg: x.pitch_deg,
            levelled: level(x.mag, x.roll_deg, x.pitch_deg).unwrap(),
            aux: [0.0; 4],
        }
    }

    /// RMS heading error after removing the mean offset, degrees.
    fn rms_after_offset(model: &SensorField, test: &[VehicleSample]) -> f64 {
        let errors: Vec<f64> = test
            .iter()
            .map(|x| wrap_pi(model.heading_rad(&reading(x)) - x.true_deg.to_radians()))
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let ms = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64;
        ms.sqrt().to_degrees()
    }

    #[test]
    fn a_level_ellipse_gives_the_magnetic_heading_up_to_one_offset() {
        let cfg = VehicleConfig {
            noise_sd: 0.0,
            ..VehicleConfig::car(0.0, 0.0)
        };
        let s = vehicle_draw(&cfg, 5);
        let r: Vec<FieldReading> = s.training.iter().map(reading).collect();
        let fit = ShapeFit::ellipse(r.iter().map(|r| (r, 1.0))).unwrap();
        for x in &r {
            assert!(fit.residual(x).abs() < 1e-9, "{}", fit.residual(x));
        }
        let model = fit.field_model(0.3, 0.0).unwrap();
        assert!(rms_after_offset(&model, &s.test) < 1e-6);
        // The offset is applied as given: headings move by 0.3 rad.
        let other = fit.field_model(0.0, 0.0).unwrap();
        let d = wrap_pi(model.heading_rad(&r[7]) - other.heading_rad(&r[7]));
        assert!((d - 0.3).abs() < 1e-9, "{d}");
    }

    #[test]
    fn an_ellipsoid_with_the_dip_gives_the_magnetic_heading_of_a_rolling_boat() {
        let cfg = VehicleConfig {
            noise_sd: 0.0,
            tilt_noise_deg: 0.0,
            ..VehicleConfig::boat(0.0)
        };
        let s = vehicle_draw(&cfg, 6);
        let r: Vec<FieldReading> = s.training.iter().map(reading).collect();
        let mut fit = ShapeFit::ellipsoid(r.iter().map(|r| (r, 1.0))).unwrap();
        let before = fit.field_model(0.0, 0.0).unwrap();
        let vertical = fit.refine_dip(r.iter().map(|r| (r, 1.0)));
        // The simulator's field: horizontal 1, vertical tan(66 deg).
        let want = (66f64.to_radians()).sin();
        assert!((vertical - want).abs() < 1e-6, "{vertical} vs {want}");
        let model = fit.field_model(0.0, vertical).unwrap();
        let (b, a) = (
            rms_after_offset(&before, &s.test),
            rms_after_offset(&model, &s.test),
        );
        assert!(a < 1e-4, "with the dip {a} deg (shape alone {b})");
        assert!(b > 10.0 * a, "the dip matters here: {b} vs {a}");
        // Magnetic heading: true heading less the declination (-14 deg),
        // less the rotation about the vertical the dip cannot see.
        let offset =
            wrap_180(model.heading_rad(&reading(&s.test[0])).to_degrees() - s.test[0].true_deg);
        assert!(offset.abs() < 30.0, "{offset}");
    }
}
