//! The change search ([`super::change`]) on compass headings: each
//! stretch's deviation curve, the classical deviation card (a Fourier
//! series of the compass heading), which a hard iron moved or a magnet
//! attached changes at every heading. The heading models' own fits are
//! flexible enough to follow the newer samples once they are the majority;
//! a deviation card per stretch is not, and says where the change is.

use std::borrow::Cow;

use nalgebra::{SMatrix, SVector};

use super::change::{self, Stretches};
use crate::angle::wrap_pi;

/// Order of each stretch's deviation card: a hard iron of up to 0.9 of the
/// field and scale factors of up to 2 bend the deviation into harmonics
/// above the second (Bowditch's), which the fourth order follows to well
/// under the change the search must see.
const ORDER: usize = 4;
/// Its coefficients: a constant, then a cosine and a sine per order.
const TERMS: usize = 2 * ORDER + 1;

/// The index (oldest first) of the first sample of a newest stretch whose
/// deviation curve differs from the older samples', if there is one
/// ([`change::change_point`]). `compass` and `reference` are the samples'
/// headings in radians, oldest first.
pub(crate) fn change_point(compass: &[f64], reference: &[f64]) -> Option<usize> {
    change::change_point(&Deviations {
        compass: Cow::Borrowed(compass),
        reference: Cow::Borrowed(reference),
    })
}

/// The window's samples, borrowed (or, thinned, owned): a window of a
/// million samples is searched without a copy or a row of terms per sample.
struct Deviations<'a> {
    compass: Cow<'a, [f64]>,
    reference: Cow<'a, [f64]>,
}

impl Deviations<'_> {
    /// Sample `i`'s deviation-card terms: a constant, then `cos k c` and
    /// `sin k c` for each order, by the angle-addition recurrence from one
    /// `sin_cos`.
    fn terms(&self, i: usize) -> SVector<f64, TERMS> {
        let (s1, c1) = self.compass[i].sin_cos();
        let mut t = SVector::<f64, TERMS>::zeros();
        t[0] = 1.0;
        let (mut c, mut s) = (c1, s1);
        for k in 1..=ORDER {
            t[2 * k - 1] = c;
            t[2 * k] = s;
            (c, s) = (c * c1 - s * s1, s * c1 + c * s1);
        }
        t
    }

    /// The weighted least-squares deviation card of the samples `range`.
    fn fit(&self, range: std::ops::Range<usize>, weights: &[f64]) -> Option<SVector<f64, TERMS>> {
        let mut ata = SMatrix::<f64, TERMS, TERMS>::zeros();
        let mut atb = SVector::<f64, TERMS>::zeros();
        for i in range.filter(|&i| weights[i] > 0.0) {
            let t = self.terms(i);
            let d = wrap_pi(self.reference[i] - self.compass[i]);
            ata.ger(weights[i], &t, &t, 1.0);
            atb.axpy(weights[i] * d, &t, 1.0);
        }
        ata.cholesky().map(|c| c.solve(&atb))
    }
}

impl Stretches for Deviations<'_> {
    type Fit = SVector<f64, TERMS>;

    fn len(&self) -> usize {
        self.compass.len()
    }

    fn reference_rad(&self, i: usize) -> f64 {
        self.reference[i]
    }

    fn residual(&self, card: &Self::Fit, i: usize) -> f64 {
        wrap_pi(self.reference[i] - self.compass[i] - card.dot(&self.terms(i)))
    }

    fn fit_stretches(&self, since: usize, weights: &[f64]) -> Option<[Self::Fit; 2]> {
        Some([
            self.fit(0..since, weights)?,
            self.fit(since..self.len(), weights)?,
        ])
    }

    fn fit_window(&self, weights: &[f64]) -> Option<Self::Fit> {
        self.fit(0..self.len(), weights)
    }

    fn thinned(&self, every: usize) -> Self {
        Deviations {
            compass: self.compass.iter().step_by(every).copied().collect(),
            reference: self.reference.iter().step_by(every).copied().collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A compass whose hard iron (in units of the field) moves at sample
    /// `step` of `n`, turning `turns` times, with a little noise.
    fn drive(n: usize, turns: f64, step: usize) -> (Vec<f64>, Vec<f64>) {
        let mut rng = crate::rng::Rng::new(3);
        let (mut compass, mut reference) = (vec![], vec![]);
        for i in 0..n {
            let psi = (turns * std::f64::consts::TAU * i as f64 / n as f64)
                .rem_euclid(std::f64::consts::TAU);
            let bias = if i < step { [0.2, -0.1] } else { [0.2, 0.3] };
            let (x, y) = (psi.cos() + bias[0], -psi.sin() + bias[1]);
            compass.push((-y).atan2(x).rem_euclid(std::f64::consts::TAU));
            reference.push(wrap_pi(psi + 0.01 * rng.normal()).rem_euclid(std::f64::consts::TAU));
        }
        (compass, reference)
    }

    #[test]
    fn a_moved_hard_iron_is_found_and_placed_minority_or_majority() {
        // Three turns; the change after one turn (the newer the majority)
        // and after two (the newer the minority).
        for step in [400, 800] {
            let (c, r) = drive(1200, 3.0, step);
            let since = change_point(&c, &r).expect("found");
            assert!(since.abs_diff(step) <= 3, "{since} for {step}");
        }
    }

    #[test]
    fn no_change_none_found() {
        let (c, r) = drive(1200, 3.0, 1200);
        assert_eq!(change_point(&c, &r), None);
        // One turn: no stretch covers enough heading to fit alone.
        let (c, r) = drive(960, 1.0, 500);
        assert_eq!(change_point(&c, &r), None);
    }
}
