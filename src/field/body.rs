//! The sensor's field in 3-D, for vehicles whose attitude varies widely (a
//! boat rolling, a drone, a hand-held device): `W (m - b) = R^T n`.
//!
//! A body-frame reading `m` of a sensor with hard iron `b` and soft iron
//! `S = W^-1`, on a vehicle with attitude `R = Rz(psi) Ry(pitch) Rx(roll)`,
//! sees the Earth's field `n` (north, east, down) as `m = S R^T n + b`.
//! With the reference heading and the tilt known, `R` is known, and
//! `W m - c - R^T n = 0` (`c = W b`) is linear and homogeneous in the 15
//! numbers of `W`, `c` and `n`: three equations per sample, the solution
//! the eigenvector of the smallest eigenvalue of the normal matrix (the
//! common scale is free and does not touch the heading). Five samples fix
//! it, so the same minimal-subset consensus as the levelled model finds the
//! clean majority.

use nalgebra::{SMatrix, SVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

use crate::heading::{LevelledField, Tilt};
use crate::samples::FieldReading;

/// Unknowns: `W` row-major (9), `c` (3), `n` (3).
const UNKNOWNS: usize = 15;
type Normal = SMatrix<f64, UNKNOWNS, UNKNOWNS>;
type Row = SVector<f64, UNKNOWNS>;

/// `R^T` for yaw, pitch and roll in radians: the Earth's frame into the
/// body's.
pub(super) fn earth_to_body(yaw: f64, pitch: f64, roll: f64) -> [[f64; 3]; 3] {
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    // Rx(roll)^T Ry(pitch)^T Rz(yaw)^T.
    [
        [cp * cy, cp * sy, -sp],
        [sr * sp * cy - cr * sy, sr * sp * sy + cr * cy, sr * cp],
        [cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cr * cp],
    ]
}

/// `W`, `c` and `n` of the model, the readings divided by `scale`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct BodyFieldModel {
    /// `W` row-major: the inverse soft iron, up to scale.
    pub(crate) w: [f64; 9],
    /// `c = W b`.
    pub(crate) c: [f64; 3],
    /// The Earth's field, north, east, down (its direction matters).
    pub(crate) n: [f64; 3],
    /// The readings' typical magnitude, which the fit divides them by.
    pub(crate) scale: f64,
}

impl BodyFieldModel {
    /// Weighted algebraic least squares of readings at known true headings
    /// `psi` (radians); `None` when the samples do not fix the model.
    pub(crate) fn fit(
        rows: impl Iterator<Item = (FieldReading, f64, f64)> + Clone,
    ) -> Option<Self> {
        let (sum, count) = rows
            .clone()
            .filter(|(_, _, w)| *w > 0.0)
            .fold((0.0, 0usize), |(s, k), (r, _, _)| {
                (s + r.mag.iter().map(|x| x * x).sum::<f64>(), k + 1)
            });
        let scale = (sum / count.max(1) as f64).sqrt();
        if !(scale.is_finite() && scale > 0.0) {
            return None;
        }
        let mut normal = Normal::zeros();
        for (r, psi, w) in rows {
            if w == 0.0 {
                continue;
            }
            let rt = earth_to_body(psi, r.pitch_deg.to_radians(), r.roll_deg.to_radians());
            let m = r.mag.map(|x| x / scale);
            for k in 0..3 {
                let mut a = Row::zeros();
                for j in 0..3 {
                    a[3 * k + j] = m[j];
                    a[12 + j] = -rt[k][j];
                }
                a[9 + k] = -1.0;
                normal.syger(w, &a, &a, 1.0);
            }
        }
        let eig = SymmetricEigen::new(normal);
        let k = eig.eigenvalues.imin();
        let v = eig.eigenvectors.column(k);
        let mut model = BodyFieldModel {
            w: [0.0; 9],
            c: [0.0; 3],
            n: [0.0; 3],
            scale,
        };
        model.w.copy_from_slice(&v.as_slice()[..9]);
        model.c.copy_from_slice(&v.as_slice()[9..12]);
        model.n.copy_from_slice(&v.as_slice()[12..]);
        model.validate().ok().map(|_| model)
    }

    /// Checks that the numbers are finite, `W` invertible and the field's
    /// horizontal part not zero; used when a model is loaded.
    pub(crate) fn validate(&self) -> Result<(), String> {
        let all = self.w.iter().chain(&self.c).chain(&self.n);
        if !(all.clone().all(|x| x.is_finite()) && self.scale.is_finite() && self.scale > 0.0) {
            return Err("3-D field model has a non-finite coefficient".into());
        }
        let norm: f64 = self.w.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(self.det().abs() > 1e-9 * norm.powi(3) && norm > 0.0) {
            return Err("3-D field model's soft-iron matrix is singular".into());
        }
        if (self.n[0] * self.n[0] + self.n[1] * self.n[1]).sqrt() <= 1e-9 * norm {
            return Err("3-D field model has no horizontal field".into());
        }
        Ok(())
    }

    fn det(&self) -> f64 {
        let w = &self.w;
        w[0] * (w[4] * w[8] - w[5] * w[7]) - w[1] * (w[3] * w[8] - w[5] * w[6])
            + w[2] * (w[3] * w[7] - w[4] * w[6])
    }

    /// The true heading (radians) of a reading: the calibrated field
    /// `W m - c`, levelled with the reading's tilt, against the field's own
    /// declination in the model.
    #[inline]
    pub(crate) fn heading_rad(&self, mag: [f64; 3], tilt: &Tilt) -> f64 {
        let v = self.calibrated(mag);
        // Eq. (1) on the calibrated field: its compass heading is
        // arg(x - i y); the true heading adds the declination arg(nN + i nE).
        let LevelledField { x, y } = tilt.level(v);
        let (n_n, n_e) = (self.n[0], self.n[1]);
        crate::angle::atan2(x * n_e - y * n_n, x * n_n + y * n_e)
    }

    /// The relative errors of the reading's calibrated field against the
    /// model's Earth field `n`, magnitude and levelled vertical component,
    /// combined in quadrature.
    #[inline]
    pub(crate) fn misfit(&self, mag: [f64; 3], tilt: &Tilt) -> f64 {
        let v = self.calibrated(mag);
        let n = (self.n[0] * self.n[0] + self.n[1] * self.n[1] + self.n[2] * self.n[2]).sqrt();
        let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let vertical = -v[0] * tilt.sin_pitch
            + v[1] * tilt.cos_pitch * tilt.sin_roll
            + v[2] * tilt.cos_pitch * tilt.cos_roll;
        let magnitude = norm / n - 1.0;
        let dip = (vertical - self.n[2]) / n;
        (magnitude * magnitude + dip * dip).sqrt()
    }

    /// The calibrated field `W m / scale - c` of a reading, in the sensor's
    /// axes.
    #[inline]
    pub(crate) fn calibrated(&self, mag: [f64; 3]) -> [f64; 3] {
        let m = mag.map(|x| x / self.scale);
        let w = &self.w;
        [
            w[0] * m[0] + w[1] * m[1] + w[2] * m[2] - self.c[0],
            w[3] * m[0] + w[4] * m[1] + w[5] * m[2] - self.c[1],
            w[6] * m[0] + w[7] * m[1] + w[8] * m[2] - self.c[2],
        ]
    }

    /// Soft iron `S = W^-1`, row-major, normalised to `det S = 1`.
    pub(crate) fn soft_iron(&self) -> [f64; 9] {
        let w = &self.w;
        let det = self.det();
        let adj = [
            w[4] * w[8] - w[5] * w[7],
            w[2] * w[7] - w[1] * w[8],
            w[1] * w[5] - w[2] * w[4],
            w[5] * w[6] - w[3] * w[8],
            w[0] * w[8] - w[2] * w[6],
            w[2] * w[3] - w[0] * w[5],
            w[3] * w[7] - w[4] * w[6],
            w[1] * w[6] - w[0] * w[7],
            w[0] * w[4] - w[1] * w[3],
        ];
        let s = adj.map(|a| a / det);
        let norm = (s[0] * (s[4] * s[8] - s[5] * s[7]) - s[1] * (s[3] * s[8] - s[5] * s[6])
            + s[2] * (s[3] * s[7] - s[4] * s[6]))
            .cbrt();
        s.map(|x| x / norm)
    }

    /// Hard iron `b = W^-1 c`, in the readings' unit.
    pub(crate) fn hard_iron(&self) -> [f64; 3] {
        let s = self.soft_iron();
        let det_w = self.det();
        // W^-1 = soft_iron() * cbrt(det S_raw) with det S_raw = 1 / det W.
        let k = self.scale / det_w.cbrt();
        [
            k * (s[0] * self.c[0] + s[1] * self.c[1] + s[2] * self.c[2]),
            k * (s[3] * self.c[0] + s[4] * self.c[1] + s[5] * self.c[2]),
            k * (s[6] * self.c[0] + s[7] * self.c[1] + s[8] * self.c[2]),
        ]
    }

    /// The Earth field's horizontal strength a sensor with soft iron of
    /// determinant 1 would read, in the readings' unit.
    pub(crate) fn strength(&self) -> f64 {
        ((self.n[0] * self.n[0] + self.n[1] * self.n[1]).sqrt() * self.scale / self.det().cbrt())
            .abs()
    }

    /// RMS distance of the weighted readings from the model, in the
    /// readings' unit (measured as `S`-normalised `|W m - c - R^T n|`).
    pub(crate) fn residual(&self, rows: impl Iterator<Item = (FieldReading, f64, f64)>) -> f64 {
        let (mut sum, mut count) = (0.0, 0usize);
        let unit = self.scale / self.det().cbrt();
        for (r, psi, w) in rows {
            if w == 0.0 {
                continue;
            }
            let rt = earth_to_body(psi, r.pitch_deg.to_radians(), r.roll_deg.to_radians());
            let m = r.mag.map(|x| x / self.scale);
            for k in 0..3 {
                let wm: f64 = (0..3).map(|j| self.w[3 * k + j] * m[j]).sum();
                let rn: f64 = (0..3).map(|j| rt[k][j] * self.n[j]).sum();
                sum += (unit * (wm - self.c[k] - rn)).powi(2);
            }
            count += 1;
        }
        (sum / count.max(1) as f64).sqrt()
    }
}
