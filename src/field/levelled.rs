//! The levelled field of a sensor with hard and soft iron, as a function of
//! the true heading: `m_h = P u(psi) + q` (plus tilt terms).
//!
//! A levelled magnetometer reading `m_h` (eq. 1) of a vehicle at true
//! heading `psi` is the Earth's horizontal field turned into the body
//! frame, scaled and skewed by soft iron and scale factors (`P`, any 2x2
//! matrix, which also absorbs declination and the mounting yaw) and offset
//! by hard iron (`q`), with `u(psi) = (cos psi, sin psi)`. With the
//! reference heading known the model is linear in its six unknowns, far
//! better conditioned than an ellipse fit of the readings alone, and it
//! holds whatever the hard iron's size: where the hard iron is stronger
//! than the Earth's field the compass heading sweeps only part of the
//! circle, but the field still determines the heading,
//! `psi = arg P^-1 (m_h - q)`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

#[cfg(test)]
use crate::angle::wrap_pi;

/// Tilt regressors of a reading: `(sin pitch, sin roll)`.
pub(crate) fn tilt_terms(roll_deg: f64, pitch_deg: f64) -> [f64; 2] {
    [pitch_deg.to_radians().sin(), roll_deg.to_radians().sin()]
}

/// `P` (row-major), `q` and `K` of the model, in the magnetometer's units.
///
/// Near level is not level: through a tilt of a few degrees the vertical
/// hard iron, and the vertical Earth field through soft iron, leak into the
/// levelled components, linearly in the tilt to first order. So the model
/// is `m_h = P u(psi) + q + K t` with `t = (sin pitch, sin roll)`; `K` is
/// fitted where the tilt varies enough to observe it, and zero otherwise
/// (a vehicle that stays level: the vertical offset is not observable, and
/// does not matter either).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct LevelledFieldModel {
    /// `[p11, p12, p21, p22]`.
    pub(crate) p: [f64; 4],
    /// Hard iron, levelled: `[q1, q2]`.
    pub(crate) q: [f64; 2],
    /// Tilt terms `[k11, k12, k21, k22]` (row-major, columns pitch and roll).
    #[serde(default)]
    pub(crate) k: [f64; 4],
}

/// The weighted normal equations of a levelled fit: the field's x and y
/// components share one design row `a`.
pub(crate) struct NormalEquations {
    ata: DMatrix<f64>,
    atx: DVector<f64>,
    aty: DVector<f64>,
}

impl NormalEquations {
    /// Empty equations in `np` coefficients.
    pub(crate) fn new(np: usize) -> Self {
        NormalEquations {
            ata: DMatrix::zeros(np, np),
            atx: DVector::zeros(np),
            aty: DVector::zeros(np),
        }
    }

    /// Adds the row `a` with weight `w` and levelled field `m`.
    pub(crate) fn add(&mut self, a: &DVector<f64>, w: f64, m: [f64; 2]) {
        self.ata.syger(w, a, a, 1.0);
        self.atx.axpy(w * m[0], a, 1.0);
        self.aty.axpy(w * m[1], a, 1.0);
    }

    /// The x and y coefficients, the diagonal ridged by 1e-12 of its mean
    /// (an exactly singular design stays refused); `None` when singular.
    pub(crate) fn solve(mut self) -> Option<(DVector<f64>, DVector<f64>)> {
        let np = self.ata.nrows();
        let scale = self.ata.trace().max(f64::MIN_POSITIVE) / np as f64;
        for k in 0..np {
            self.ata[(k, k)] += 1e-12 * scale;
        }
        let chol = self.ata.cholesky()?;
        Some((chol.solve(&self.atx), chol.solve(&self.aty)))
    }
}

/// The tilt terms `K` (`[k11, k12, k21, k22]`) of solutions `x` and `y`
/// whose tilt columns `columns` start at `offset`; the others are 0.
pub(crate) fn tilt_terms_of(
    x: &DVector<f64>,
    y: &DVector<f64>,
    columns: &[usize],
    offset: usize,
) -> [f64; 4] {
    let mut k = [0.0; 4];
    for (c, &j) in columns.iter().enumerate() {
        k[j] = x[offset + c];
        k[2 + j] = y[offset + c];
    }
    k
}

/// One sample of a field fit: levelled field, `(cos psi, sin psi)` of the
/// true heading, tilt terms, least-squares weight.
pub(crate) type FieldRow = ([f64; 2], (f64, f64), [f64; 2], f64);

impl LevelledFieldModel {
    /// Weighted least squares of the levelled fields at known true
    /// headings, with the tilt terms whose `tilt[j]` is true; `None` when
    /// the weighted samples do not fix the model (fewer distinct headings
    /// than it has coefficients) or it is degenerate.
    pub(crate) fn fit(
        rows: impl Iterator<Item = FieldRow>,
        tilt: [bool; 2],
    ) -> Option<LevelledFieldModel> {
        let columns: Vec<usize> = (0..2).filter(|&j| tilt[j]).collect();
        let np = 3 + columns.len();
        let mut normal = NormalEquations::new(np);
        let mut a = DVector::<f64>::zeros(np);
        for (m, (c, s), t, w) in rows {
            if w == 0.0 {
                continue;
            }
            a[0] = c;
            a[1] = s;
            a[2] = 1.0;
            for (k, &j) in columns.iter().enumerate() {
                a[3 + k] = t[j];
            }
            normal.add(&a, w, m);
        }
        let (x, y) = normal.solve()?;
        let model = LevelledFieldModel {
            p: [x[0], x[1], y[0], y[1]],
            q: [x[2], y[2]],
            k: tilt_terms_of(&x, &y, &columns, 3),
        };
        model.validate().ok().map(|_| model)
    }

    /// Checks that the numbers are finite and `P` invertible; used when a
    /// model is loaded.
    pub(crate) fn validate(&self) -> Result<(), String> {
        if !self
            .p
            .iter()
            .chain(&self.q)
            .chain(&self.k)
            .all(|x| x.is_finite())
        {
            return Err("field model has a non-finite coefficient".into());
        }
        let norm2: f64 = self.p.iter().map(|x| x * x).sum();
        if !(self.det().abs() > 1e-9 * norm2 && norm2 > 0.0) {
            return Err("field model's soft-iron matrix is singular".into());
        }
        Ok(())
    }

    fn det(&self) -> f64 {
        self.p[0] * self.p[3] - self.p[1] * self.p[2]
    }

    /// Field strength the model implies: `sqrt |det P|`, the horizontal
    /// field's magnitude in the magnetometer's units.
    pub(crate) fn strength(&self) -> f64 {
        self.det().abs().sqrt()
    }

    /// The levelled field the model predicts at true heading `psi`
    /// (radians) and tilt terms `t`.
    pub(crate) fn predict(&self, psi: f64, t: [f64; 2]) -> [f64; 2] {
        let (s, c) = psi.sin_cos();
        let (p, k) = (&self.p, &self.k);
        [
            p[0] * c + p[1] * s + self.q[0] + k[0] * t[0] + k[1] * t[1],
            p[2] * c + p[3] * s + self.q[1] + k[2] * t[0] + k[3] * t[1],
        ]
    }

    /// What the report says of the model, its residual measured over the
    /// weighted samples.
    pub(crate) fn calibration(
        &self,
        samples: impl Iterator<Item = super::Sample>,
    ) -> super::FieldCalibration {
        let (mut sum, mut count) = (0.0, 0usize);
        for (r, psi, w) in samples {
            if w > 0.0 {
                let p = self.predict(psi, tilt_terms(r.roll_deg, r.pitch_deg));
                sum += (r.levelled.x - p[0]).powi(2) + (r.levelled.y - p[1]).powi(2);
                count += 1;
            }
        }
        let [p11, p12, p21, p22] = self.p;
        super::FieldCalibration {
            variant: if self.k.iter().any(|&k| k != 0.0) {
                super::FieldVariant::LevelledTilt
            } else {
                super::FieldVariant::Levelled
            },
            soft_iron: [p11, p12, 0.0, p21, p22, 0.0, 0.0, 0.0, 0.0],
            hard_iron: [self.q[0], self.q[1], 0.0],
            tilt_terms: self.k,
            field_strength: self.strength(),
            field_residual: (sum / count.max(1) as f64).sqrt(),
            ..Default::default()
        }
    }

    /// The true heading (radians, `(-pi, pi]`) of a levelled reading with
    /// tilt terms `t` ([`tilt_terms`]).
    /// The relative error of the reading's field strength, `||P^-1 (m - q
    /// - K t)| - 1|`.
    #[inline]
    pub(crate) fn misfit(&self, m: [f64; 2], t: [f64; 2]) -> f64 {
        let k = &self.k;
        let dx = m[0] - self.q[0] - k[0] * t[0] - k[1] * t[1];
        let dy = m[1] - self.q[1] - k[2] * t[0] - k[3] * t[1];
        let [a, b, c, d] = self.p;
        let det = self.det();
        let (u, v) = ((d * dx - b * dy) / det, (-c * dx + a * dy) / det);
        ((u * u + v * v).sqrt() - 1.0).abs()
    }

    /// The true heading (radians) of the levelled field `m` at tilt terms
    /// `t`: the direction of `P^-1 (m - q - K t)`.
    #[inline]
    pub(crate) fn heading_rad(&self, m: [f64; 2], t: [f64; 2]) -> f64 {
        let k = &self.k;
        let dx = m[0] - self.q[0] - k[0] * t[0] - k[1] * t[1];
        let dy = m[1] - self.q[1] - k[2] * t[0] - k[3] * t[1];
        let [a, b, c, d] = self.p;
        // P^-1 (m - q - K t) up to the factor 1 / det, whose sign flips both.
        let (u, v) = (d * dx - b * dy, -c * dx + a * dy);
        let sign = self.det().signum();
        crate::angle::atan2(sign * v, sign * u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A car's sensor: hard iron three times the field, skewed soft iron,
    /// 14 degrees of declination absorbed by P.
    fn sensor() -> LevelledFieldModel {
        let d = 14f64.to_radians();
        let (sd, cd) = d.sin_cos();
        // body field at true heading psi: (cos(psi - d), -sin(psi - d)).
        let s = [[1.1, 0.15], [0.05, 0.8]];
        let rot = [[cd, sd], [sd, -cd]];
        let mut p = [0.0; 4];
        for r in 0..2 {
            for c in 0..2 {
                p[2 * r + c] = s[r][0] * rot[0][c] + s[r][1] * rot[1][c];
            }
        }
        LevelledFieldModel {
            p,
            q: [2.5, -1.6],
            k: [0.0; 4],
        }
    }

    fn reading(model: &LevelledFieldModel, psi: f64) -> [f64; 2] {
        let (s, c) = psi.sin_cos();
        [
            model.p[0] * c + model.p[1] * s + model.q[0],
            model.p[2] * c + model.p[3] * s + model.q[1],
        ]
    }

    #[test]
    fn recovers_a_sensor_whose_hard_iron_exceeds_the_field_and_inverts_it() {
        let truth = sensor();
        let psi: Vec<f64> = (0..180).map(|k| (k as f64 * 2.0).to_radians()).collect();
        let m: Vec<[f64; 2]> = psi.iter().map(|&p| reading(&truth, p)).collect();
        let fit = LevelledFieldModel::fit(
            m.iter()
                .zip(&psi)
                .map(|(m, p)| (*m, (p.cos(), p.sin()), [0.0; 2], 1.0)),
            [false; 2],
        )
        .unwrap();
        for (a, b) in fit
            .p
            .iter()
            .chain(&fit.q)
            .zip(truth.p.iter().chain(&truth.q))
        {
            assert!((a - b).abs() < 1e-9, "{fit:?}");
        }
        for (&p, &mi) in psi.iter().zip(&m) {
            assert!(wrap_pi(fit.heading_rad(mi, [0.0; 2]) - p).abs() < 1e-9);
        }
        // The compass heading covers only part of the circle.
        let gap = crate::coverage::largest_gap_deg(m.iter().map(|m| {
            crate::heading::heading_of(crate::heading::LevelledField { x: m[0], y: m[1] }).unwrap()
        }));
        assert!(gap > 180.0, "compass gap {gap}");
    }
}
