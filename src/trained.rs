//! The trained calibration as `correct` applies it: a lookup table that
//! evaluates a model of any kind in a few nanoseconds.
//!
//! Every heading model maps the compass heading to the correction `true -
//! compass`. A field model first turns the levelled field into a heading
//! with its hard and soft iron, and the table corrects that heading.
//! Evaluating twelve logsig neurons costs twelve exponentials, so once
//! trained (or loaded) the model is tabulated with its exact slope at 2048
//! headings and `correct` runs a cubic Hermite interpolation: it differs
//! from the model by less than 1e-6 degrees (a test checks it) and is built
//! deterministically from the weights, so a loaded model corrects
//! bit-identically to the saved one.

use crate::angle::{wrap_180, wrap_360};
use crate::error::Error;
use crate::field::aux::AuxOffsets;
use crate::field::SensorField;
use crate::heading::{heading_of, level, LevelledField, Tilt};
use crate::models::Correction;

/// Nodes of the correction table round the circle.
const TABLE_NODES: usize = 2048;
/// Points at which a field model's compass-heading table samples the
/// model round the circle before it is tabulated at the nodes.
const COMPASS_SAMPLES: usize = 16 * TABLE_NODES;

/// A correction `true - x` tabulated with its slope at `TABLE_NODES + 1`
/// headings `x`, evaluated by cubic Hermite interpolation.
///
/// Each interval between two nodes keeps its cubic's four coefficients
/// side by side (32 bytes, aligned): one heading reads one block, and a
/// batch evaluates four headings at once ([`simd`]) with the same
/// operations in the same order as [`Table::eval`], so both give the same
/// bits.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Table {
    /// The cubic on interval `j` (nodes `j` and `j + 1`), `j = 0..N`.
    cubics: Box<[Cubic; TABLE_NODES]>,
    /// The correction and slope at the last node (`360` degrees), which no
    /// interval starts at; kept for [`Table::check`].
    end: [f64; 2],
}

/// `[a, b, c, d]` of `a u^3 + b u^2 + c u + d` on one interval, `u` in
/// `[0, 1]` from its start: the Hermite cubic through the values `y0, y1`
/// and slopes `m0, m1` (degrees per node step) of its two nodes, so `d =
/// y0` and `c = m0`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
struct Cubic([f64; 4]);

impl Cubic {
    fn hermite(y0: f64, m0: f64, y1: f64, m1: f64) -> Self {
        Cubic([
            2.0 * (y0 - y1) + m0 + m1,
            3.0 * (y1 - y0) - 2.0 * m0 - m1,
            m0,
            y0,
        ])
    }
}

impl Table {
    /// Tabulates `f(x) = (correction, slope in degrees per degree)`.
    fn new(f: impl Fn(&[f64], &mut [(f64, f64)])) -> Self {
        let step_deg = 360.0 / TABLE_NODES as f64;
        let at: Vec<f64> = (0..=TABLE_NODES).map(|j| j as f64 * step_deg).collect();
        let mut values = vec![(0.0, 0.0); at.len()];
        f(&at, &mut values);
        let nodes: Vec<[f64; 2]> = values.iter().map(|&(y, dy)| [y, dy * step_deg]).collect();
        Self::from_nodes(&nodes)
    }

    /// The table through `TABLE_NODES + 1` nodes `[correction, slope in
    /// degrees per node step]`.
    fn from_nodes(nodes: &[[f64; 2]]) -> Self {
        debug_assert_eq!(nodes.len(), TABLE_NODES + 1);
        let cubics = nodes
            .windows(2)
            .map(|w| Cubic::hermite(w[0][0], w[0][1], w[1][0], w[1][1]))
            .collect::<Box<[Cubic]>>()
            .try_into()
            .expect("one cubic between each two of the TABLE_NODES + 1 nodes");
        Table {
            cubics,
            end: nodes[TABLE_NODES],
        }
    }

    /// The nodes `[correction, slope in degrees per node step]`, `j =
    /// 0..=N`.
    fn nodes(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.cubics
            .iter()
            .map(|c| [c.0[3], c.0[2]])
            .chain(std::iter::once(self.end))
    }

    /// Checks every value and slope: finite, a correction within
    /// `max_deg` and a slope (degrees per degree) within `max_slope`.
    ///
    /// A table that passes corrects every finite heading to a finite one:
    /// the Hermite basis has `h00, h01` in `[0, 1]` and `|h10|, |h11| <=
    /// 4/27` on `[0, 1]`, so `|correction| <= 2 * max_deg + 2 * 4/27 *
    /// max_slope * 360/2048` (under 800 degrees for the model's own table),
    /// added to `x` in `[0, 360)`: finite, and `wrap_360` of a finite angle
    /// is finite. The evaluation computes the same cubic from coefficients
    /// a few times those bounds, far from overflow. `correct` needs no
    /// guard of its own.
    fn check(&self, max_deg: f64, max_slope: f64) -> Result<(), String> {
        let step_deg = 360.0 / TABLE_NODES as f64;
        for (j, [y, m]) in self.nodes().enumerate() {
            let at = j as f64 * step_deg;
            if !y.is_finite() || !m.is_finite() {
                return Err(format!(
                    "the model's correction is not finite at heading {at} deg"
                ));
            }
            if y.abs() > max_deg {
                return Err(format!(
                    "the model corrects heading {at} deg by {y} deg, beyond +-{max_deg} deg"
                ));
            }
            if (m / step_deg).abs() > max_slope {
                return Err(format!(
                    "the model's correction has slope {} deg/deg at heading {at} deg, \
                     beyond +-{max_slope}",
                    m / step_deg
                ));
            }
        }
        Ok(())
    }

    /// True heading in `[0, 360)` for `x` degrees (finite).
    #[inline(always)]
    pub(crate) fn eval(&self, x_deg: f64) -> f64 {
        let x = fast_wrap_360(x_deg);
        let t = x * (TABLE_NODES as f64 / 360.0);
        // `x` is in [0, 360), `t` in [0, TABLE_NODES]; the clamp also maps
        // a NaN to 0 (f64::max returns the other argument).
        let clamped = t.max(0.0).min((TABLE_NODES - 1) as f64);
        // SAFETY: `clamped` is finite and in [0, TABLE_NODES - 1].
        let i = unsafe { clamped.to_int_unchecked::<u32>() } as usize;
        let u = t - i as f64;
        let [a, b, c, d] = self.cubics[i].0;
        // Horner's order: one instruction fewer than Estrin's, and the
        // batch, four lanes of independent headings, is bound by
        // instructions, not by this chain.
        fast_wrap_360(x + (((a * u + b) * u + c) * u + d))
    }

    /// The interpolated value at `t` node steps from the first node (`t`
    /// in `[0, TABLE_NODES]`; NaN gives NaN), without wrapping, for a
    /// table that is periodic up to a whole turn (the last node's value
    /// is the first's plus 360, as the field kernel's: `TABLE_NODES`
    /// itself is evaluated as node 0, a turn lower); its cubic fused where
    /// `FUSED` (code compiled with FMA, and SSE4.1's rounding).
    #[inline(always)]
    pub(crate) fn eval_units<const FUSED: bool>(&self, t: f64) -> f64 {
        let f = |a: f64, b: f64, c: f64| if FUSED { a.mul_add(b, c) } else { a * b + c };
        // The interval's index within the table whatever `t` is (masked,
        // not clamped: the clamp's two comparisons would wait on `t`), and
        // the fraction beside it, both straight from `t`.
        let (whole, u) = if FUSED {
            #[cfg(target_arch = "x86_64")]
            {
                // SAFETY: FUSED code is compiled with SSE2 (x86_64).
                let whole =
                    unsafe { std::arch::x86_64::_mm_cvttsd_si64(std::arch::x86_64::_mm_set_sd(t)) };
                (whole, t - t.floor())
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                let whole = t as i64;
                (whole, t - whole as f64)
            }
        } else {
            let whole = t as i64;
            (whole, t - whole as f64)
        };
        let i = (whole as usize) & (TABLE_NODES - 1);
        // SAFETY: i < TABLE_NODES, the length of `cubics`.
        let [a, b, c, d] = unsafe { self.cubics.get_unchecked(i) }.0;
        // (c u + d) + u^2 (a u + b): Estrin's order, two steps shorter
        // than Horner's for a caller that waits on the result.
        f(u * u, f(a, u, b), f(c, u, d))
    }

    /// [`Table::eval`] of every `x_deg[i]` (finite) into `true_deg[i]`
    /// (the same length), bit for bit, four at a time where the CPU can.
    pub(crate) fn eval_batch(&self, x_deg: &[f64], true_deg: &mut [f64]) {
        assert_eq!(x_deg.len(), true_deg.len());
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { simd::eval_batch_avx2(self, x_deg, true_deg) };
            return;
        }
        for (out, &x) in true_deg.iter_mut().zip(x_deg) {
            *out = self.eval(x);
        }
    }
}

/// Whether every value is finite, four at a time with AVX2 where the CPU
/// has it (a batch's inputs are all checked before any is corrected).
pub(crate) fn all_finite(xs: &[f64]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { simd::all_finite_avx2(xs) };
    }
    // Blocks of eight without an early exit vectorise.
    xs.chunks(8)
        .all(|block| block.iter().fold(true, |ok, x| ok & x.is_finite()))
}

#[cfg(target_arch = "x86_64")]
mod simd;

mod field_kernel;
use field_kernel::FieldKernel;

mod export_c;

/// Largest correction, degrees, a loaded model may apply anywhere on the
/// circle. A correction is an angle: a trained one stays within a half turn
/// of its offset, itself in `[-180, 180)`.
pub(crate) const MAX_CORRECTION_DEG: f64 = 360.0;

/// The error of a call given `given` auxiliary inputs by a model that
/// takes `takes`.
#[cold]
pub(crate) fn wrong_aux_count(takes: usize, given: usize) -> Error {
    Error::InvalidArgument(if takes == 0 {
        format!(
            "{given} auxiliary inputs given, but this calibration takes none \
             (Config::aux_inputs, MagcalConfig.aux_inputs, is 0): call the form without _aux"
        )
    } else {
        format!(
            "{given} auxiliary inputs given, but this calibration takes {takes} \
             (Config::aux_inputs, MagcalConfig.aux_inputs): give n_aux = {takes} with the \
             _aux forms (correct_mag_aux, magcal_correct_mag_aux)"
        )
    })
}

/// Largest slope of a loaded correction, degrees per degree of compass
/// heading. A calibration turns the compass heading into a true heading
/// that moves with it (a trained network's slope is a few degrees per
/// degree at most); a thousand is far beyond any compass, and keeps the
/// interpolation between nodes within a few tens of degrees of them.
pub(crate) const MAX_SLOPE: f64 = 1000.0;

/// The calibration that `correct` applies.
///
/// ```
/// use magcal::{Calibrator, Config};
///
/// let mut cal = Calibrator::new(Config::default())?;
/// for i in 0..720 {
///     let truth = i as f64 * 0.5;
///     cal.add_sample(truth + 4.0, truth)?; // a compass 4 degrees high
/// }
/// cal.train()?;
/// let model = cal.model().expect("trained");
/// assert!(!model.reads_field()); // a heading model
/// assert!((model.correction_exact_deg(104.0) + 4.0).abs() < 0.1); // true - compass
/// assert!((model.correction().offset_deg() + 4.0).abs() < 0.1);
/// # Ok::<(), magcal::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TrainedModel {
    correction: Correction,
    /// The field model of a model that reads the field.
    field: Option<SensorField>,
    /// The correction of the model's input heading: the compass heading for
    /// a heading model, the field model's own heading for a field model.
    table: Table,
    /// A field model's correction of the compass heading, where the compass
    /// heading determines the true heading (see [`compass_table`]).
    compass: Option<Table>,
    /// A field model's `correct_mag`, worked out ahead.
    kernel: Option<FieldKernel>,
    /// A levelled field model's coefficient covariance.
    spread: Option<crate::field::Spread>,
    /// A field model's residual growth with the attitude.
    attitude: Option<crate::field::AttitudeSpread>,
    /// A field model's offsets per unit of its auxiliary inputs.
    aux: Option<AuxOffsets>,
}

impl TrainedModel {
    /// Tabulates a trained correction.
    pub(crate) fn new(correction: Correction) -> Self {
        let table = Table::new(|x, out| correction.eval_deg_all(x, out));
        let field = correction.field().copied();
        let compass = match correction.compass() {
            Some(network) => Some(Table::new(|x, out| network.eval_deg_all(x, out))),
            None => field.and_then(|f| compass_table(&f, &table)),
        };
        let kernel = field.as_ref().map(|f| FieldKernel::new(f, &correction));
        TrainedModel {
            field,
            spread: correction.spread().copied(),
            attitude: correction.attitude().copied(),
            aux: correction.aux().cloned(),
            correction,
            table,
            compass,
            kernel,
        }
    }

    /// Checks the tables as a whole, as `correct` will use them; used when
    /// a model is loaded (its weights may be finite and its outputs not).
    /// The model's own table: every value and slope finite, every
    /// correction within [`MAX_CORRECTION_DEG`] and every slope within
    /// [`MAX_SLOPE`]. A field model's compass-heading table, derived from
    /// the field fit (steep where a strong hard iron makes the compass
    /// crawl): finite, within loose bounds that keep its interpolation
    /// finite.
    pub(crate) fn check(&self) -> Result<(), String> {
        self.table.check(MAX_CORRECTION_DEG, MAX_SLOPE)?;
        if let Some(compass) = &self.compass {
            compass
                .check(1e6, 1e9)
                .map_err(|e| format!("compass-heading table: {e}"))?;
        }
        if let Some(kernel) = &self.kernel {
            kernel.check()?;
        }
        Ok(())
    }

    /// The trained correction.
    pub fn correction(&self) -> &Correction {
        &self.correction
    }

    /// The model with the offsets per unit of its auxiliary inputs (a
    /// field model; any other unchanged).
    pub(crate) fn with_aux(mut self, aux: AuxOffsets) -> Self {
        if self.field.is_some() {
            self.correction = self.correction.with_aux(aux.clone());
            self.aux = Some(aux);
        }
        self
    }

    /// The auxiliary inputs the model takes
    /// ([`Config::aux_inputs`](crate::Config::aux_inputs)); 0 for a model
    /// trained without them.
    #[inline]
    pub fn aux_inputs(&self) -> usize {
        self.aux.as_ref().map_or(0, AuxOffsets::count)
    }

    /// The offsets per unit of the auxiliary inputs, where it takes any.
    pub(crate) fn aux(&self) -> Option<&AuxOffsets> {
        self.aux.as_ref()
    }

    /// The reading `mag` without the field of the auxiliary inputs `aux`
    /// (as many as [`TrainedModel::aux_inputs`], finite); `mag` itself for
    /// a model without them.
    #[inline]
    pub(crate) fn compensate(&self, mag: [f64; 3], aux: &[f64]) -> Result<[f64; 3], Error> {
        let takes = self.aux_inputs();
        if aux.len() != takes {
            return Err(wrong_aux_count(takes, aux.len()));
        }
        for (k, &a) in aux.iter().enumerate() {
            crate::fitted::check_finite(&format!("aux[{k}]"), a)?;
        }
        Ok(match &self.aux {
            Some(offsets) => offsets.compensate(mag, aux),
            None => mag,
        })
    }

    /// [`TrainedModel::correct_mag`] of a reading with the auxiliary
    /// inputs given with it (`n_aux` must be [`TrainedModel::aux_inputs`]):
    /// their field is taken off the reading first.
    pub fn correct_mag_aux(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
        aux: &[f64],
    ) -> Result<f64, Error> {
        let mag = self.compensate(mag, aux)?;
        self.correct_mag(mag, roll_deg, pitch_deg)
    }

    /// The correction `true - x` in degrees straight from the model, `x`
    /// its input heading (the compass heading of a heading model).
    pub fn correction_exact_deg(&self, compass_deg: f64) -> f64 {
        self.correction.eval_deg(wrap_360(compass_deg)).0
    }

    /// True if the model reads the magnetometer field
    /// ([`TrainedModel::correct_mag`]) rather than the compass heading.
    pub fn reads_field(&self) -> bool {
        self.field.is_some()
    }

    /// True heading in `[0, 360)` for a raw body-frame magnetometer
    /// reading with its roll and pitch in degrees, for a model of any kind:
    /// a heading model corrects the reading's compass heading (eq. 1 and
    /// 2), a field model the heading its hard and soft iron give. Fails for
    /// non-finite numbers, a pitch outside `[-90, 90]`, and (heading models
    /// only) a zero horizontal field.
    ///
    /// Small enough to inline where it is called: the reading goes on to
    /// the field kernel as five numbers in registers (a `[f64; 3]` argument
    /// of a call goes through memory, written in two stores and read back
    /// in loads that straddle them, which the CPU cannot forward: each call
    /// then waited for the one before it to retire), and only a reading the
    /// kernel declines takes the careful path.
    #[inline(always)]
    pub fn correct_mag(&self, mag: [f64; 3], roll_deg: f64, pitch_deg: f64) -> Result<f64, Error> {
        let [mx, my, mz] = mag;
        match self.correct_mag_fast(mx, my, mz, roll_deg, pitch_deg) {
            Some(heading) => Ok(heading),
            None => self.correct_mag_slow(mag, roll_deg, pitch_deg),
        }
    }

    /// [`TrainedModel::correct_mag`] of the readings that need no care,
    /// `None` for the rest (which may still have a heading).
    #[inline(always)]
    fn correct_mag_fast(
        &self,
        mx: f64,
        my: f64,
        mz: f64,
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Option<f64> {
        match &self.kernel {
            Some(kernel) => kernel.correct([mx, my, mz], roll_deg, pitch_deg),
            None => self.correct_mag_heading(mx, my, mz, roll_deg, pitch_deg),
        }
    }

    /// A heading model's `correct_mag`, `None` where it fails.
    #[inline(never)]
    fn correct_mag_heading(
        &self,
        mx: f64,
        my: f64,
        mz: f64,
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Option<f64> {
        let levelled = level([mx, my, mz], roll_deg, pitch_deg).ok()?;
        Some(self.table.eval(heading_of(levelled).ok()?))
    }

    /// [`TrainedModel::correct_mag`] of a reading the fast path declined:
    /// the heading taken with care, or the error.
    #[cold]
    #[inline(never)]
    fn correct_mag_slow(&self, mag: [f64; 3], roll_deg: f64, pitch_deg: f64) -> Result<f64, Error> {
        self.correct_mag_parts::<false>(mag, roll_deg, pitch_deg)
            .map(|(h, _)| h)
    }

    /// The standard deviation, degrees, that a levelled field model's own
    /// uncertainty gives the heading of the reading `mag` at `roll_deg`,
    /// `pitch_deg` beyond what it has at its training samples
    /// ([`crate::field::Spread::excess_sd_rad`], at the linear fit's own
    /// heading): zero where the training's samples were, growing where
    /// the fit extrapolates; 0 for a model that keeps no covariance.
    pub(crate) fn spread_deg(&self, mag: [f64; 3], roll_deg: f64, pitch_deg: f64) -> f64 {
        match (&self.spread, &self.field) {
            (Some(s), Some(SensorField::Levelled(m))) => {
                let Ok(l) = level(mag, roll_deg, pitch_deg) else {
                    return 0.0;
                };
                let psi = m.heading_rad([l.x, l.y], crate::field::tilt_terms(roll_deg, pitch_deg));
                s.excess_sd_rad(m, psi, roll_deg, pitch_deg).to_degrees()
            }
            _ => 0.0,
        }
    }

    /// The model with a field model's residual growth with the attitude
    /// (kept in its correction, so that files carry it); the tables stay.
    pub(crate) fn with_attitude(mut self, attitude: crate::field::AttitudeSpread) -> Self {
        self.correction = self.correction.with_attitude(attitude);
        self.attitude = self.correction.attitude().copied();
        self
    }

    /// The standard deviation, degrees, that a field model's residuals
    /// grew by with the attitude's departure from the training's median
    /// ([`crate::field::AttitudeSpread`]), at `roll_deg`, `pitch_deg`; 0
    /// for a model that keeps none.
    #[inline]
    pub(crate) fn attitude_deg(&self, roll_deg: f64, pitch_deg: f64) -> f64 {
        self.attitude
            .as_ref()
            .map_or(0.0, |a| a.excess_sd_rad(roll_deg, pitch_deg).to_degrees())
    }

    /// [`TrainedModel::correct_mag`] and, for a field model, how far the
    /// reading's field lies from the fitted Earth field, relative to its
    /// strength ([`SensorField::misfit`]); `None` for a heading model.
    #[inline]
    pub(crate) fn correct_mag_with_misfit(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Result<(f64, Option<f64>), Error> {
        self.correct_mag_parts::<true>(mag, roll_deg, pitch_deg)
    }

    #[inline(always)]
    fn correct_mag_parts<const MISFIT: bool>(
        &self,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Result<(f64, Option<f64>), Error> {
        let Some(kernel) = &self.kernel else {
            return Ok((
                self.table
                    .eval(heading_of(level(mag, roll_deg, pitch_deg)?)?),
                None,
            ));
        };
        let heading = match kernel.correct(mag, roll_deg, pitch_deg) {
            Some(h) => h,
            None => Self::correct_mag_careful(kernel, mag, roll_deg, pitch_deg)?,
        };
        let misfit = match (MISFIT, &self.field) {
            (true, Some(f)) => {
                let tilt = Tilt::new(roll_deg, pitch_deg);
                Some(f.misfit(mag, tilt.level(mag), &tilt))
            }
            _ => None,
        };
        Ok((heading, misfit))
    }

    /// A field model's `correct_mag` of the readings its kernel declines:
    /// the error for numbers that are not valid, else the heading taken
    /// with care.
    #[cold]
    #[inline(never)]
    fn correct_mag_careful(
        kernel: &FieldKernel,
        mag: [f64; 3],
        roll_deg: f64,
        pitch_deg: f64,
    ) -> Result<f64, Error> {
        // level() says what is wrong with the numbers.
        level(mag, roll_deg, pitch_deg)?;
        let heading = kernel.correct_careful(mag, roll_deg, pitch_deg);
        // A guard, not arithmetic: an extreme reading (finite, but near
        // f64::MAX) can overflow the field model's products.
        if !heading.is_finite() {
            return Err(Error::InvalidArgument(
                "the reading gives no finite heading through the field model".into(),
            ));
        }
        Ok(heading)
    }

    /// True heading in `[0, 360)` for a compass heading in degrees
    /// (finite). A field model corrects a compass heading only where it
    /// determines the true heading, the hard iron weaker than the Earth's
    /// field: for a level fit through the field model itself, for a sensor
    /// that tilts with the heading network trained beside it on the same
    /// samples (what a heading-only calibration gives: a compass heading
    /// cannot carry the tilt's effect on the hard iron, `correct_mag` can);
    /// otherwise this fails naming `correct_mag`.
    #[inline]
    pub fn correct(&self, compass_deg: f64) -> Result<f64, Error> {
        Ok(self.compass_table()?.eval(compass_deg))
    }

    /// The table that corrects compass headings.
    #[inline]
    pub(crate) fn compass_table(&self) -> Result<&Table, Error> {
        match (&self.field, &self.compass) {
            (None, _) => Ok(&self.table),
            (Some(_), Some(t)) => Ok(t),
            (Some(_), None) => Err(Error::InvalidArgument(
                "this calibration is a field model whose compass heading does not determine \
                 the true heading (the hard iron outweighs the Earth's field, so the compass \
                 heading does not turn once with the vehicle): call correct_mag \
                 (magcal_correct_mag) with the magnetometer reading and its tilt"
                    .into(),
            )),
        }
    }
}

/// A levelled field model's correction as a function of the compass
/// heading of a level sensor, where that heading determines the true one:
/// the model's levelled field round the circle must turn once, always
/// forward, about the origin. Sampled at `COMPASS_SAMPLES` true headings,
/// inverted, and tabulated like any correction (with `field_table`, the
/// correction of the field model's heading). `None` where the hard iron
/// outweighs the field, and for the forms that need the tilt (tilt terms,
/// 3-D): a compass heading cannot say how the tilt moved the hard iron's
/// share, and the pipeline trains a heading network for those
/// ([`Correction::with_compass`]).
fn compass_table(field: &SensorField, field_table: &Table) -> Option<Table> {
    let SensorField::Levelled(model) = field else {
        return None;
    };
    if field.needs_tilt() {
        return None;
    }
    let step = 360.0 / COMPASS_SAMPLES as f64;
    // (unwrapped compass heading, true heading) round the circle.
    let mut points = Vec::with_capacity(COMPASS_SAMPLES + 1);
    let mut unwrapped = 0.0;
    let mut previous = None;
    for k in 0..=COMPASS_SAMPLES {
        let psi = k as f64 * step;
        let [x, y] = model.predict(psi.to_radians(), [0.0; 2]);
        let compass = heading_of(LevelledField { x, y }).ok()?;
        match previous {
            None => unwrapped = compass,
            Some(p) => {
                let d = wrap_180(compass - p);
                if d <= 0.0 {
                    return None; // the compass turns back: not invertible
                }
                unwrapped += d;
            }
        }
        previous = Some(compass);
        let true_deg = field_table.eval(psi);
        points.push((unwrapped, psi + wrap_180(true_deg - psi)));
    }
    let start = points[0].0;
    if (points[COMPASS_SAMPLES].0 - start - 360.0).abs() > 1e-6 {
        return None;
    }
    // The correction true - compass at compass heading c, by linear
    // interpolation between the samples, and its slope.
    let at = |c: f64| -> (f64, f64) {
        let c = start + (c - start).rem_euclid(360.0);
        let k = points
            .partition_point(|p| p.0 <= c)
            .clamp(1, COMPASS_SAMPLES);
        let ((c0, t0), (c1, t1)) = (points[k - 1], points[k]);
        let u = (c - c0) / (c1 - c0);
        let true_deg = t0 + u * (t1 - t0);
        (wrap_180(true_deg - c), (t1 - t0) / (c1 - c0) - 1.0)
    };
    Some(Table::new(|x, out| {
        for (o, &c) in out.iter_mut().zip(x) {
            *o = at(c);
        }
    }))
}

/// [`wrap_360`] without the division for the usual inputs within one turn.
#[inline]
fn fast_wrap_360(deg: f64) -> f64 {
    if (0.0..360.0).contains(&deg) {
        deg + 0.0 // -0.0 becomes 0.0
    } else if (-360.0..0.0).contains(&deg) {
        let r = deg + 360.0;
        if r >= 360.0 {
            0.0
        } else {
            r
        }
    } else if (360.0..720.0).contains(&deg) {
        deg - 360.0
    } else {
        wrap_360(deg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angle::wrap_180;

    /// The AVX2 path of `correct_mag` gives the scalar path's headings
    /// within rounding, for every field form and for readings that must
    /// fail.
    #[test]
    fn the_vector_correction_agrees_with_the_scalar_one() {
        use crate::sim::{vehicle_draw, VehicleConfig};
        use crate::{Calibrator, Config, ModelKind};
        for (vehicle, form) in [
            (VehicleConfig::car(0.0, 0.0), crate::FieldVariant::Levelled),
            (
                VehicleConfig::car(3.0, 0.0),
                crate::FieldVariant::LevelledTilt,
            ),
            (VehicleConfig::handheld(0.0), crate::FieldVariant::Body),
        ] {
            let s = vehicle_draw(&vehicle, 3);
            let mut cal = Calibrator::new(Config {
                model: ModelKind::Field,
                ..Config::default()
            })
            .unwrap();
            for x in &s.training {
                cal.add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
                    .unwrap();
            }
            let report = cal.train().unwrap();
            assert_eq!(report.field.map(|f| f.variant), Some(form));
            let model = cal.model().unwrap();
            let kernel = model.kernel.as_ref().unwrap();
            let plain = kernel.plain();
            let f = model.field.as_ref().unwrap();
            let (mut worst, mut worst_exact) = (0.0f64, 0.0f64);
            for x in &s.test {
                // The dispatched path, and the plain one.
                let (a, misfit) = model
                    .correct_mag_parts::<true>(x.mag, x.roll_deg, x.pitch_deg)
                    .unwrap();
                let b = plain.correct(x.mag, x.roll_deg, x.pitch_deg).unwrap();
                worst = worst.max(wrap_180(a - b).abs());
                // And the model itself: the field model's heading, the
                // correction from the network.
                let tilt = Tilt::new_scalar(x.roll_deg, x.pitch_deg);
                let levelled = tilt.level(x.mag);
                let heading = wrap_360(f.heading_of(x.mag, levelled, &tilt).to_degrees());
                let exact = heading + model.correction_exact_deg(heading);
                worst_exact = worst_exact.max(wrap_180(a - exact).abs());
                assert!((misfit.unwrap() - f.misfit(x.mag, levelled, &tilt)).abs() < 1e-12);
            }
            assert!(worst < 1e-9, "{form:?}: {worst} deg");
            assert!(worst_exact < 1e-6, "{form:?}: {worst_exact} deg");
            for (mag, roll, pitch) in [
                ([f64::NAN, 1.0, 1.0], 0.0, 0.0),
                ([1.0, f64::INFINITY, 1.0], 0.0, 0.0),
                ([1.0, 1.0, -f64::INFINITY], 0.0, 0.0),
                ([1.0, 1.0, 1.0], f64::INFINITY, 0.0),
                ([1.0, 1.0, 1.0], f64::NAN, 0.0),
                ([1.0, 1.0, 1.0], 0.0, 91.0),
                ([1.0, 1.0, 1.0], 0.0, f64::NAN),
            ] {
                assert!(model.correct_mag_parts::<false>(mag, roll, pitch).is_err());
                assert!(plain.correct(mag, roll, pitch).is_none());
            }
            // A huge reading: both paths fail, or both give a heading.
            let huge = [f64::MAX, -f64::MAX, f64::MAX];
            let (a, b) = (
                model.correct_mag_parts::<false>(huge, 1.0, 2.0),
                plain.correct_careful(huge, 1.0, 2.0),
            );
            assert_eq!(a.is_ok(), b.is_finite(), "{a:?} {b:?}");
            // Rolls beyond the vector reduction's range take the careful
            // path, and give the heading of the same roll within a turn.
            let x = &s.test[0];
            let turned = model.correct_mag(x.mag, x.roll_deg + 360e15, x.pitch_deg);
            assert!(turned.is_ok_and(|h| (0.0..360.0).contains(&h)));
            assert!(kernel
                .correct(x.mag, x.roll_deg + 360e15, x.pitch_deg)
                .is_none());
            // A calibrated field of exactly zero: the heading of (1, 0).
            assert!(plain
                .correct_careful(x.mag, x.roll_deg, x.pitch_deg)
                .is_finite());
        }
    }

    #[test]
    fn table_matches_the_network() {
        let m = TrainedModel::new(
            serde_json::from_value(serde_json::json!({
                "kind": "network",
                "offset_deg": 12.5,
                "network": {
                    "w_cos": [3.0, -2.5, 0.4, 1.0],
                    "w_sin": [-1.0, 2.0, 4.0, -3.5],
                    "b_hidden": [0.2, -0.5, 1.0, 0.0],
                    "v": [0.6, -0.9, 0.3, 0.45],
                    "c": -0.1
                }
            }))
            .unwrap(),
        );
        let mut worst = 0.0f64;
        for k in 0..100_000 {
            let h = k as f64 * 0.0036 - 2.0;
            let want = wrap_360(h + m.correction_exact_deg(h));
            let got = m.correct(h).unwrap();
            assert!((0.0..360.0).contains(&got));
            worst = worst.max(wrap_180(got - want).abs());
        }
        assert!(worst < 1e-6, "table differs from network by {worst} deg");
    }

    fn network(c: f64, v0: f64, offset_deg: f64) -> TrainedModel {
        TrainedModel::new(
            serde_json::from_value(serde_json::json!({
                "kind": "network",
                "offset_deg": offset_deg,
                "network": {
                    "w_cos": [3.0, -2.5],
                    "w_sin": [-1.0, 2.0],
                    "b_hidden": [0.2, -0.5],
                    "v": [v0, -0.9],
                    "c": c
                }
            }))
            .unwrap(),
        )
    }

    #[test]
    fn check_refuses_tables_that_blow_up() {
        assert_eq!(network(-0.1, 0.6, 12.5).check(), Ok(()));
        for (c, v0, offset) in [
            (1e307, 0.6, 0.0),
            (f64::MAX, 0.6, 0.0),
            (-0.1, 1e308, 0.0),
            (-0.1, 0.6, 1e300),
            (-0.1, 0.6, 400.0),
            // Large but finite weights: a correction of tens of turns.
            (100.0, 0.6, 0.0),
        ] {
            let m = network(c, v0, offset);
            assert!(m.check().is_err(), "c {c}, v {v0}, offset {offset}");
        }
    }

    /// The bound the check's comment proves: the largest values and slopes
    /// it lets through still correct to finite headings in range.
    #[test]
    fn a_table_at_the_check_limits_corrects_to_finite_headings() {
        let mut m = network(-0.1, 0.6, 12.5);
        let step = 360.0 / TABLE_NODES as f64;
        let nodes: Vec<[f64; 2]> = (0..=TABLE_NODES)
            .map(|j| {
                let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
                [sign * MAX_CORRECTION_DEG, -sign * MAX_SLOPE * step]
            })
            .collect();
        m.table = Table::from_nodes(&nodes);
        assert_eq!(m.check(), Ok(()));
        for k in 0..200_000 {
            let h = k as f64 * 0.0018 - 1.0;
            let got = m.correct(h).unwrap();
            assert!(
                got.is_finite() && (0.0..360.0).contains(&got),
                "{h} -> {got}"
            );
        }
    }

    /// Headings a batch must give the same bits for as `eval`: every
    /// branch of the wrap (negative, one turn up, many turns, the values
    /// that round to a full turn), node boundaries, and groups of four that
    /// mix them.
    fn awkward_headings() -> Vec<f64> {
        let mut h: Vec<f64> = (0..4000).map(|k| k as f64 * 0.3601 - 700.0).collect();
        h.extend([
            0.0,
            -0.0,
            -1e-17,
            -360.0,
            -360.0 - 1e-13,
            359.99999999999994,
            360.0,
            719.9999999999999,
            720.0,
            1e12,
            -1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            360.0 / 2048.0,
            180.0,
        ]);
        let mut rng = crate::rng::Rng::new(5);
        h.extend((0..4001).map(|_| rng.range(-2000.0, 2000.0)));
        h
    }

    fn assert_batch_is_eval(table: &Table, headings: &[f64]) {
        let mut out = vec![f64::NAN; headings.len()];
        table.eval_batch(headings, &mut out);
        for (&h, &got) in headings.iter().zip(&out) {
            assert_eq!(got.to_bits(), table.eval(h).to_bits(), "{h}: {got}");
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut out = vec![f64::NAN; headings.len()];
            // SAFETY: the CPU has AVX2.
            unsafe { simd::eval_batch_avx2(table, headings, &mut out) };
            for (&h, &got) in headings.iter().zip(&out) {
                assert_eq!(got.to_bits(), table.eval(h).to_bits(), "avx2 {h}: {got}");
            }
        }
    }

    #[test]
    fn batch_gives_the_bits_of_eval() {
        let h = awkward_headings();
        // Tails of every length after the groups of four.
        for n in [0, 1, 2, 3, 4, 5, 7, 9, h.len()] {
            assert_batch_is_eval(&network(-0.1, 0.6, 12.5).table, &h[..n]);
        }
        // Inputs and sums within [-360, 720) all through: the one pass
        // alone, with no group left to the scalar code.
        let within: Vec<f64> = h
            .iter()
            .copied()
            .filter(|x| (0.0..360.0).contains(x))
            .collect();
        assert!(within.len() > 1000);
        assert_batch_is_eval(&network(-0.1, 0.6, 12.5).table, &within);
        // A batch large enough for streaming stores, its output starting
        // off their 32-byte alignment (one to three headings one by one
        // first), in range and not.
        let mut rng = crate::rng::Rng::new(6);
        let large: Vec<f64> = (0..(1 << 17) + 7).map(|_| rng.range(0.0, 360.0)).collect();
        for (offset, last) in [(0, 360.0), (1, 359.0), (3, 1000.0)] {
            let mut headings = large.clone();
            *headings.last_mut().unwrap() = last;
            let table = &network(-0.1, 0.6, 12.5).table;
            let mut out = vec![f64::NAN; headings.len() + offset];
            table.eval_batch(&headings, &mut out[offset..]);
            for (&h, &got) in headings.iter().zip(&out[offset..]) {
                assert_eq!(got.to_bits(), table.eval(h).to_bits(), "{h}: {got}");
            }
        }
        // Large corrections push sums outside [-360, 720): the scalar
        // fallback of a group.
        assert_batch_is_eval(&network(2.0, 0.6, 300.0).table, &h);
        let step = 360.0 / TABLE_NODES as f64;
        let nodes: Vec<[f64; 2]> = (0..=TABLE_NODES)
            .map(|j| {
                let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
                [sign * MAX_CORRECTION_DEG, -sign * MAX_SLOPE * step]
            })
            .collect();
        assert_batch_is_eval(&Table::from_nodes(&nodes), &h);
    }

    /// The coefficients, in the order the table evaluates them, give the
    /// Hermite cubic of the nodes.
    #[test]
    fn horner_form_is_the_hermite_cubic() {
        let table = &network(-0.1, 0.6, 12.5).table;
        let nodes: Vec<[f64; 2]> = table.nodes().collect();
        let step = 360.0 / TABLE_NODES as f64;
        let mut worst = 0.0f64;
        for k in 0..20_000 {
            let x = k as f64 * 0.018;
            let t = x / step;
            let i = (t as usize).min(TABLE_NODES - 1);
            let u = t - i as f64;
            let ([y0, m0], [y1, m1]) = (nodes[i], nodes[i + 1]);
            let (u2, u3) = (u * u, u * u * u);
            let hermite = (2.0 * u3 - 3.0 * u2 + 1.0) * y0
                + (u3 - 2.0 * u2 + u) * m0
                + (-2.0 * u3 + 3.0 * u2) * y1
                + (u3 - u2) * m1;
            worst = worst.max(wrap_180(table.eval(x) - wrap_360(x + hermite)).abs());
        }
        assert!(worst < 1e-12, "{worst} deg");
    }

    #[test]
    fn all_finite_finds_every_value_that_is_not() {
        let mut xs: Vec<f64> = (0..1000).map(|k| k as f64 * 0.37 - 100.0).collect();
        xs.extend([0.0, -0.0, f64::MAX, f64::MIN, f64::MIN_POSITIVE, 1e-310]);
        assert!(all_finite(&xs));
        assert!(all_finite(&[]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            // Every position: the blocks of eight, the tail.
            for i in 0..xs.len() {
                let mut ys = xs.clone();
                ys[i] = bad;
                assert!(!all_finite(&ys), "{bad} at {i}");
                assert!(!all_finite(&ys[i..]), "{bad} first");
            }
        }
    }

    #[test]
    fn fast_wrap_agrees_with_wrap() {
        for x in [
            -1e9, -720.0, -360.0, -1e-17, 0.0, 359.999, 360.0, 719.0, 720.0, 1e12,
        ] {
            assert_eq!(fast_wrap_360(x), wrap_360(x), "{x}");
        }
    }
}
