//! The bounded window of training samples.
//!
//! A calibrator may run for hours beside a GPS/INS; the window keeps the
//! newest `max_samples` pairs so memory stays fixed and a retraining follows
//! the current magnetic environment.

use std::collections::VecDeque;

use crate::heading::LevelledField;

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
}

/// First-in, first-out window of at most `capacity` samples.
#[derive(Debug, Clone)]
pub struct SampleWindow {
    samples: VecDeque<Sample>,
    capacity: usize,
    dropped: u64,
}

impl SampleWindow {
    /// An empty window holding at most `capacity` samples (at least 1).
    pub fn new(capacity: usize) -> Self {
        SampleWindow {
            samples: VecDeque::new(),
            capacity: capacity.max(1),
            dropped: 0,
        }
    }

    /// Adds a sample, dropping the oldest when full.
    pub fn push(&mut self, s: Sample) {
        if self.samples.len() == self.capacity {
            self.samples.pop_front();
            self.dropped += 1;
        }
        self.samples.push_back(s);
    }

    /// Number of samples held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Samples dropped because the window was full, since the last
    /// [`SampleWindow::reset_dropped`].
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Starts counting dropped samples afresh.
    pub fn reset_dropped(&mut self) {
        self.dropped = 0;
    }

    /// Drops every sample.
    pub fn clear(&mut self) {
        self.samples.clear();
    }

    /// Samples without a reference heading.
    pub(crate) fn unreferenced(&self) -> usize {
        self.samples
            .iter()
            .filter(|s| s.reference_deg.is_none())
            .count()
    }

    /// The window of the samples that carry a reference heading, in order,
    /// with the same capacity and dropped count.
    pub(crate) fn referenced(&self) -> SampleWindow {
        SampleWindow {
            samples: self
                .samples
                .iter()
                .filter(|s| s.reference_deg.is_some())
                .copied()
                .collect(),
            capacity: self.capacity,
            dropped: self.dropped,
        }
    }

    /// The window of the newest `count` samples, with the same capacity and
    /// no dropped count.
    pub(crate) fn newest(&self, count: usize) -> SampleWindow {
        let skip = self.samples.len().saturating_sub(count);
        SampleWindow {
            samples: self.samples.iter().skip(skip).copied().collect(),
            capacity: self.capacity,
            dropped: 0,
        }
    }

    /// Oldest first, mutable (training marks rejected samples).
    pub fn iter_mut(&mut self) -> impl ExactSizeIterator<Item = &mut Sample> + '_ {
        self.samples.iter_mut()
    }

    /// Oldest first.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &Sample> + '_ {
        self.samples.iter()
    }
}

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
                rejected: false,
            });
        }
        assert_eq!(w.len(), 3);
        let kept: Vec<f64> = w.iter().map(|s| s.compass_deg).collect();
        assert_eq!(kept, vec![2.0, 3.0, 4.0]);
        assert_eq!(w.dropped(), 2);
        w.reset_dropped();
        assert_eq!(w.dropped(), 0);
        w.clear();
        assert_eq!(w.len(), 0);
    }
}
