//! The bounded window of training samples.
//!
//! A calibrator may run for hours beside a GPS/INS; the window keeps the
//! newest `max_samples` pairs so memory stays fixed and a retraining follows
//! the current magnetic environment.

use std::collections::VecDeque;

use crate::coverage::{bin_of, BIN_COUNT};
use crate::heading::LevelledField;
use crate::reserve::Reserve;

/// One training pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Compass heading, degrees in `[0, 360)`.
    pub compass_deg: f64,
    /// Reference (true) heading, degrees in `[0, 360)`; `None` for a
    /// reading added without one
    /// ([`add_field_sample`](crate::Calibrator::add_field_sample)).
    pub reference_deg: Option<f64>,
    /// The magnetometer reading the compass heading came from, when the
    /// sample was added as one; the field models read it.
    pub field: Option<FieldReading>,
    /// The accuracy the reference's source stated for it (one standard
    /// deviation, degrees: u-blox `headAcc`, Android `bearingAccuracy`),
    /// where it was added with one
    /// ([`add_mag_sample_with_accuracy`](crate::Calibrator::add_mag_sample_with_accuracy)):
    /// the fit weighs the sample by it.
    pub reference_accuracy_deg: Option<f64>,
    /// Whether the last training that saw this sample rejected it as
    /// disturbed (false until then).
    pub rejected: bool,
}

impl Sample {
    /// The reference heading, NaN for a sample without one: for the stages
    /// that see only referenced samples ([`SampleWindow::referenced`]).
    #[inline]
    pub(crate) fn reference(&self) -> f64 {
        self.reference_deg.unwrap_or(f64::NAN)
    }
}

/// The worst stated reference accuracy (degrees) a sample keeps its
/// reference with: a course that uncertain is no help to a fit whose noise
/// is a few degrees, and where its vehicle stands still, a random heading
/// that would count as coverage.
pub(crate) const MAX_REFERENCE_ACCURACY_DEG: f64 = 15.0;

/// A raw magnetometer reading with its tilt, as `add_mag_sample` took it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldReading {
    /// Body-frame field (x forward, y right, z down), the sensor's unit.
    pub mag: [f64; 3],
    /// Roll, degrees.
    pub roll_deg: f64,
    /// Pitch, degrees.
    pub pitch_deg: f64,
    /// The field levelled with that tilt (eq. 1).
    pub levelled: LevelledField,
    /// The auxiliary inputs given with the reading
    /// ([`Config::aux_inputs`](crate::Config::aux_inputs) of them, the
    /// rest 0): battery current, throttle, a relay's state.
    pub aux: [f64; 4],
}

/// First-in, first-out window of at most `capacity` samples, stored by
/// column: 17 bytes a sample (compass, reference, flags), and a field
/// reading only for the samples that carry one.
#[derive(Debug, Clone)]
pub struct SampleWindow {
    compass_deg: VecDeque<f64>,
    /// NaN for a sample without a reference (a reference is always finite).
    reference_deg: VecDeque<f64>,
    /// [`REJECTED`] and [`HAS_FIELD`] of each sample.
    flags: VecDeque<u8>,
    /// The readings of the samples flagged [`HAS_FIELD`], in order.
    fields: VecDeque<FieldReading>,
    /// The reference accuracies of the samples flagged [`HAS_ACCURACY`],
    /// in order.
    accuracies: VecDeque<f64>,
    capacity: usize,
    dropped: u64,
    /// The field samples the window let go, kept by heading
    /// ([`crate::Config::keep_per_sector`]; empty when it is 0).
    reserve: Reserve<Sample>,
}

/// The 10-degree sector a sample is kept in: its reference heading's, or
/// its compass heading's without one.
fn sector_of(s: &Sample) -> usize {
    bin_of(s.reference_deg.unwrap_or(s.compass_deg))
}

/// A sample's flag: the last training rejected it.
const REJECTED: u8 = 1;
/// A sample's flag: it carries a field reading.
const HAS_FIELD: u8 = 2;
/// A sample's flag: its reference carries a stated accuracy.
const HAS_ACCURACY: u8 = 4;

impl SampleWindow {
    /// Bytes a sample takes: its compass and reference headings and flags.
    pub(crate) const BYTES_PER_SAMPLE: usize = 2 * std::mem::size_of::<f64>() + 1;
    /// Bytes a field reading takes on top, for a sample that carries one.
    pub(crate) const BYTES_PER_READING: usize = std::mem::size_of::<FieldReading>();

    /// An empty window holding at most `capacity` samples (at least 1).
    pub fn new(capacity: usize) -> Self {
        SampleWindow {
            compass_deg: VecDeque::new(),
            reference_deg: VecDeque::new(),
            flags: VecDeque::new(),
            fields: VecDeque::new(),
            accuracies: VecDeque::new(),
            capacity: capacity.max(1),
            dropped: 0,
            reserve: Reserve::new(0),
        }
    }

    /// [`SampleWindow::new`], keeping up to `per_sector` of the field
    /// samples it drops in each 10-degree sector of heading
    /// ([`crate::Config::keep_per_sector`]).
    pub(crate) fn keeping(capacity: usize, per_sector: usize) -> Self {
        SampleWindow {
            reserve: Reserve::new(per_sector),
            ..SampleWindow::new(capacity)
        }
    }

    /// The window training sees: the kept samples a sector lacks
    /// ([`Reserve::lead`]), oldest first, then the window's own; with how
    /// many kept samples lead it. `None` when nothing is kept that the
    /// window lacks.
    pub(crate) fn training_view(&self) -> Option<(SampleWindow, usize)> {
        if self.reserve.len() == 0 {
            return None;
        }
        let mut have = [0usize; BIN_COUNT];
        for s in self.iter() {
            have[sector_of(&s)] += 1;
        }
        let lead = self.reserve.lead(&have);
        if lead.is_empty() {
            return None;
        }
        let mut view = SampleWindow::new(lead.len() + self.len());
        for s in &lead {
            view.push(**s);
        }
        for s in self.iter() {
            view.push(s);
        }
        view.dropped = self.dropped;
        Some((view, lead.len()))
    }

    /// The window with each field reading replaced by `f` of it (its
    /// compass heading taken again from the new reading), the same capacity
    /// and dropped count; `None` where `f` gives none.
    pub(crate) fn map_fields(
        &self,
        f: impl Fn(&FieldReading) -> Option<FieldReading>,
    ) -> Option<SampleWindow> {
        let mut w = self.emptied(self.dropped);
        for mut s in self.iter() {
            if let Some(r) = &s.field {
                let r = f(r)?;
                s.compass_deg = crate::heading::heading_of(r.levelled).ok()?;
                s.field = Some(r);
            }
            w.push(s);
        }
        Some(w)
    }

    /// Drops the kept samples (a signature change made them the older
    /// regime's).
    pub(crate) fn drop_kept(&mut self) {
        self.reserve.clear();
    }

    /// An empty window with the capacity and dropped count of `self`.
    fn emptied(&self, dropped: u64) -> Self {
        SampleWindow {
            dropped,
            ..SampleWindow::new(self.capacity)
        }
    }

    /// Adds a sample, dropping the oldest when full (into the reserve, if
    /// the window keeps one and the sample carries the field).
    pub fn push(&mut self, s: Sample) {
        if self.len() == self.capacity {
            let compass_deg = self.compass_deg.pop_front().unwrap_or(f64::NAN);
            let reference = self.reference_deg.pop_front().unwrap_or(f64::NAN);
            let flags = self.flags.pop_front().unwrap_or(0);
            let field = if flags & HAS_FIELD != 0 {
                self.fields.pop_front()
            } else {
                None
            };
            let accuracy = if flags & HAS_ACCURACY != 0 {
                self.accuracies.pop_front()
            } else {
                None
            };
            if self.reserve.per_sector() > 0 && field.is_some() {
                let reference_deg = (!reference.is_nan()).then_some(reference);
                let dropped = Sample {
                    compass_deg,
                    reference_deg,
                    field,
                    reference_accuracy_deg: accuracy,
                    rejected: false,
                };
                self.reserve.keep(sector_of(&dropped), dropped);
            }
            self.dropped += 1;
        }
        self.compass_deg.push_back(s.compass_deg);
        self.reference_deg
            .push_back(s.reference_deg.unwrap_or(f64::NAN));
        let mut flags = if s.rejected { REJECTED } else { 0 };
        if let Some(f) = s.field {
            flags |= HAS_FIELD;
            self.fields.push_back(f);
        }
        if let Some(a) = s.reference_accuracy_deg {
            flags |= HAS_ACCURACY;
            self.accuracies.push_back(a);
        }
        self.flags.push_back(flags);
    }

    /// Number of samples held.
    pub fn len(&self) -> usize {
        self.compass_deg.len()
    }

    /// Samples dropped because the window was full, since the last
    /// [`SampleWindow::forget_dropped`].
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// No longer counts the first `n` dropped samples (a training that
    /// began when `n` had been dropped reported them; those dropped since
    /// are the next training's).
    pub(crate) fn forget_dropped(&mut self, n: u64) {
        self.dropped = self.dropped.saturating_sub(n);
    }

    /// Drops every sample.
    pub fn clear(&mut self) {
        let per_sector = self.reserve.per_sector();
        *self = self.emptied(self.dropped);
        self.reserve = Reserve::new(per_sector);
    }

    /// Samples without a reference heading.
    pub(crate) fn unreferenced(&self) -> usize {
        self.reference_deg.iter().filter(|r| r.is_nan()).count()
    }

    /// The window of the samples that carry a reference heading, in order,
    /// with the same capacity and dropped count.
    pub(crate) fn referenced(&self) -> SampleWindow {
        let mut w = self.emptied(self.dropped);
        for s in self.iter().filter(|s| s.reference_deg.is_some()) {
            w.push(s);
        }
        w
    }

    /// The window of the newest `count` samples, with the same capacity and
    /// no dropped count.
    pub(crate) fn newest(&self, count: usize) -> SampleWindow {
        let skip = self.len().saturating_sub(count);
        let mut w = self.emptied(0);
        for s in self.iter().skip(skip) {
            w.push(s);
        }
        w
    }

    /// Marks each sample, oldest first, rejected or not (training's
    /// verdict); samples beyond `rejected` keep their mark.
    ///
    /// Over the ring's two slices, branch-free, so that the compiler
    /// vectorises it: a shared calibrator marks under the window's mutex,
    /// which adds wait for (an element at a time through the deque's
    /// iterator, 24 000 marks held an add up for some 20 us).
    pub(crate) fn set_rejected(&mut self, rejected: &[bool]) {
        let (front, back) = self.flags.as_mut_slices();
        let (r_front, r_back) = rejected.split_at(front.len().min(rejected.len()));
        mark_rejected(front, r_front);
        mark_rejected(back, r_back);
    }

    /// The compass headings, oldest first, to change in tests.
    #[cfg(test)]
    pub(crate) fn compass_mut(&mut self) -> impl Iterator<Item = &mut f64> + '_ {
        self.compass_deg.iter_mut()
    }

    /// The samples, oldest first.
    pub fn iter(&self) -> Samples<'_> {
        Samples {
            window: self,
            next: 0,
            fields: self.fields.iter(),
            accuracies: self.accuracies.iter(),
        }
    }
}

/// Sets each flag's [`REJECTED`] bit from `rejected`, as far as both go.
fn mark_rejected(flags: &mut [u8], rejected: &[bool]) {
    for (f, &r) in flags.iter_mut().zip(rejected) {
        *f = (*f & !REJECTED) | (u8::from(r) * REJECTED);
    }
}

/// The samples of a [`SampleWindow`], oldest first, by value.
#[derive(Debug, Clone)]
pub struct Samples<'a> {
    window: &'a SampleWindow,
    next: usize,
    fields: std::collections::vec_deque::Iter<'a, FieldReading>,
    accuracies: std::collections::vec_deque::Iter<'a, f64>,
}

impl Iterator for Samples<'_> {
    type Item = Sample;

    #[inline]
    fn next(&mut self) -> Option<Sample> {
        let w = self.window;
        let i = self.next;
        let flags = *w.flags.get(i)?;
        self.next += 1;
        let reference = w.reference_deg[i];
        Some(Sample {
            compass_deg: w.compass_deg[i],
            reference_deg: (!reference.is_nan()).then_some(reference),
            field: if flags & HAS_FIELD != 0 {
                self.fields.next().copied()
            } else {
                None
            },
            reference_accuracy_deg: if flags & HAS_ACCURACY != 0 {
                self.accuracies.next().copied()
            } else {
                None
            },
            rejected: flags & REJECTED != 0,
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.window.len() - self.next;
        (left, Some(left))
    }
}

impl ExactSizeIterator for Samples<'_> {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_the_oldest_when_full() {
        let mut w = SampleWindow::new(3);
        for i in 0..5 {
            w.push(Sample {
                compass_deg: i as f64,
                reference_deg: Some(0.0),
                field: None,
                reference_accuracy_deg: None,
                rejected: false,
            });
        }
        assert_eq!(w.len(), 3);
        let kept: Vec<f64> = w.iter().map(|s| s.compass_deg).collect();
        assert_eq!(kept, vec![2.0, 3.0, 4.0]);
        assert_eq!(w.dropped(), 2);
        w.forget_dropped(w.dropped());
        assert_eq!(w.dropped(), 0);
        w.clear();
        assert_eq!(w.len(), 0);
    }

    #[test]
    fn keeps_fields_rejections_and_missing_references_in_order() {
        let reading = |x: f64| FieldReading {
            mag: [x, 0.0, 0.0],
            roll_deg: 0.0,
            pitch_deg: 0.0,
            levelled: crate::heading::level([x, 0.0, 0.0], 0.0, 0.0).unwrap(),
            aux: [0.0; 4],
        };
        let mut w = SampleWindow::new(4);
        let all: Vec<Sample> = (0..7)
            .map(|i| Sample {
                compass_deg: i as f64,
                reference_deg: (i % 3 != 1).then_some(10.0 * i as f64),
                field: (i % 2 == 0).then(|| reading(1.0 + i as f64)),
                reference_accuracy_deg: (i % 3 != 2).then_some(0.5 * i as f64),
                rejected: false,
            })
            .collect();
        for &s in &all {
            w.push(s);
        }
        assert_eq!(w.iter().len(), 4);
        assert_eq!(w.iter().collect::<Vec<_>>(), all[3..]);
        w.set_rejected(&[true, false, true]);
        let rejected: Vec<bool> = w.iter().map(|s| s.rejected).collect();
        assert_eq!(rejected, [true, false, true, false]);
        assert_eq!(w.unreferenced(), 1);
        let referenced: Vec<f64> = w.referenced().iter().map(|s| s.compass_deg).collect();
        assert_eq!(referenced, [3.0, 5.0, 6.0]);
        assert_eq!(
            w.newest(2).iter().collect::<Vec<_>>()[1].field,
            all[6].field
        );
    }
}
