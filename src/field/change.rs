//! The change search ([`crate::robust::change`]) on the sensor's field: each
//! stretch's hard and soft iron, a change of which is what a device
//! switched on or equipment moved makes.

use std::borrow::Cow;

use nalgebra::DVector;

use super::levelled::{tilt_terms_of, NormalEquations};
use super::{LevelledFieldModel, SensorField, Variant};
use crate::angle::wrap_pi;
use crate::robust::change::{self, Stretches};
use crate::samples::FieldReading;

/// The index (oldest first) of the first sample of a newest stretch whose
/// field differs from the older samples', if there is one
/// ([`change::change_point`]).
pub(crate) fn change_point(readings: &[FieldReading], psi: &[f64]) -> Option<usize> {
    change::change_point(&Split::new(
        Cow::Borrowed(readings),
        Cow::Borrowed(psi),
        None,
    ))
}

/// The window's samples, to be split into an older and a newest stretch:
/// borrowed, or owned when thinned.
struct Split<'a> {
    readings: Cow<'a, [FieldReading]>,
    psi: Cow<'a, [f64]>,
    variant: Variant,
    /// Each reading's tilt terms.
    tilt: Vec<[f64; 2]>,
}

impl Stretches for Split<'_> {
    type Fit = SensorField;

    fn len(&self) -> usize {
        self.readings.len()
    }

    fn reference_rad(&self, i: usize) -> f64 {
        self.psi[i]
    }

    fn residual(&self, model: &SensorField, i: usize) -> f64 {
        wrap_pi(self.psi[i] - model.heading_rad(&self.readings[i]))
    }

    fn fit_stretches(&self, since: usize, weights: &[f64]) -> Option<[SensorField; 2]> {
        if let Variant::Levelled { tilt } = self.variant {
            if tilt.iter().any(|&t| t) {
                return self.levelled_with_common_tilt(since, tilt, weights);
            }
        }
        let fit = |range: std::ops::Range<usize>| {
            SensorField::fit(
                self.variant,
                range.map(|i| (self.readings[i], self.psi[i], weights[i])),
            )
        };
        Some([fit(0..since)?, fit(since..self.readings.len())?])
    }

    fn fit_window(&self, weights: &[f64]) -> Option<SensorField> {
        SensorField::fit(
            self.variant,
            (0..self.readings.len()).map(|i| (self.readings[i], self.psi[i], weights[i])),
        )
    }

    fn thinned(&self, every: usize) -> Self {
        Split::new(
            self.readings.iter().step_by(every).copied().collect(),
            self.psi.iter().step_by(every).copied().collect(),
            Some(self.variant),
        )
    }
}

impl<'a> Split<'a> {
    /// The samples with their tilt terms, in the field form `variant` (by
    /// default the one their tilts call for).
    fn new(
        readings: Cow<'a, [FieldReading]>,
        psi: Cow<'a, [f64]>,
        variant: Option<Variant>,
    ) -> Self {
        let tilt: Vec<[f64; 2]> = readings
            .iter()
            .map(|r| super::tilt_terms(r.roll_deg, r.pitch_deg))
            .collect();
        Split {
            variant: variant.unwrap_or_else(|| Variant::for_tilt(&tilt)),
            readings,
            psi,
            tilt,
        }
    }

    /// Both stretches' levelled fields `m_h = P u(psi) + q + K t` with
    /// their own `P` and `q` and one `K`, by weighted least squares: a
    /// change of the hard iron moves `q` (and the soft iron `P`), not how
    /// the tilt moves the field, and a stretch of a turn or two sees too
    /// little of the tilt (a car's rolls and pitches last minutes) to fix
    /// `K` alone: fitted apart, each stretch's `K` would miss the other's
    /// tilts without any change.
    fn levelled_with_common_tilt(
        &self,
        since: usize,
        tilt: [bool; 2],
        weights: &[f64],
    ) -> Option<[SensorField; 2]> {
        let columns: Vec<usize> = (0..2).filter(|&j| tilt[j]).collect();
        let np = 6 + columns.len();
        let mut normal = NormalEquations::new(np);
        let mut a = DVector::<f64>::zeros(np);
        for (i, &w) in weights.iter().enumerate() {
            if w == 0.0 {
                continue;
            }
            let (s, c) = self.psi[i].sin_cos();
            let o = if i < since { 0 } else { 3 };
            a.fill(0.0);
            a[o] = c;
            a[o + 1] = s;
            a[o + 2] = 1.0;
            for (k, &j) in columns.iter().enumerate() {
                a[6 + k] = self.tilt[i][j];
            }
            let m = self.readings[i].levelled;
            normal.add(&a, w, [m.x, m.y]);
        }
        let (x, y) = normal.solve()?;
        let k = tilt_terms_of(&x, &y, &columns, 6);
        let stretch = |o: usize| {
            let model = LevelledFieldModel {
                p: [x[o], x[o + 1], y[o], y[o + 1]],
                q: [x[o + 2], y[o + 2]],
                k,
            };
            model.validate().ok().map(|_| SensorField::Levelled(model))
        };
        Some([stretch(0)?, stretch(3)?])
    }
}
