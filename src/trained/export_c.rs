//! A trained calibration as one dependency-free C99 header, for a
//! microcontroller that cannot link the library (issue 23): what `correct`
//! and `correct_mag` apply, the tables and the affine field kernel, as
//! `static const` data and `static inline` functions.
//!
//! The header holds two forms and the includer picks one: `double` (the
//! default) with the library's own cubics bit for bit, and `float` (with
//! `<PREFIX>_FLOAT` defined) for an FPU that has single precision only
//! (Cortex-M4F), its tables the Hermite cubics through every
//! [`FLOAT_STRIDE`]-th node of the library's, rounded to `float`: a quarter
//! of the flash, where the model is smooth enough on that scale to stay
//! within [`FLOAT_TABLE_BUDGET_DEG`] of the library's table (else through
//! every second node, or every node). `tests/export_c.rs` checks both forms
//! against the library on every model kind.
//!
//! The generated code repeats the library's arithmetic in the same order
//! where it can (the heading table's Horner chain, the kernel's affine map
//! and Estrin chain, the sine and cosine in degrees reduced about a
//! multiple of 90, fdlibm's arc tangent), so that the double form is within
//! rounding of the library. It needs from `<math.h>` only `fabs`, `sqrt`
//! (the accuracy; the FPU's instruction where errno is off,
//! `-fno-math-errno`), `isfinite`, `signbit` and `NAN`, and from
//! `<stdint.h>` the index types: angles beyond a turn are reduced by an
//! exact long division rather than `fmod`, so that no library routine and
//! none of its static data is linked.

use std::fmt::Write;

use super::field_kernel::Form;
use super::{Cubic, Table, TrainedModel, TABLE_NODES};
use crate::error::Error;
use crate::field::SensorField;
use crate::report::TrainReport;

/// The float form's tables keep every `FLOAT_STRIDE`-th node of the
/// library's (512 intervals: 8 KiB a table).
pub(crate) const FLOAT_STRIDE: usize = 4;

/// Longest prefix accepted: with the longest suffix
/// (`_correct_mag_with_accuracy`) an identifier stays within the 63
/// characters C99 keeps significant.
pub(crate) const MAX_PREFIX_LEN: usize = 32;

impl TrainedModel {
    /// This calibration as one self-contained C99 header: `static const`
    /// tables and the `static inline` functions `<prefix>_correct`,
    /// `<prefix>_correct_mag`, `<prefix>_correct_with_accuracy` and
    /// `<prefix>_correct_mag_with_accuracy`, computing in the type
    /// `<prefix>_real`: `double`, or `float` where `<PREFIX>_FLOAT` (the
    /// prefix in capitals) is defined before the include. Each returns the
    /// true heading in `[0, 360)`, or NaN for a non-finite input and where
    /// the library's call would fail. The header includes `<stdint.h>` and
    /// `<math.h>` only, allocates nothing and keeps no state; `report` (the
    /// model's, [`Calibrator::report`](crate::Calibrator::report)) gives
    /// the accuracy and the comment that describes the model.
    ///
    /// `prefix` must be a C identifier of at most 32 characters that does
    /// not start with an underscore (file-scope names starting with one are
    /// reserved); otherwise this fails with [`Error::InvalidArgument`].
    ///
    /// ```
    /// use magcal::{Calibrator, Config};
    /// let mut cal = Calibrator::new(Config::default()).unwrap();
    /// for k in 0..360 {
    ///     let truth = k as f64;
    ///     let compass = truth + 8.0 * truth.to_radians().sin() - 3.0;
    ///     cal.add_sample(compass, truth).unwrap();
    /// }
    /// cal.train().unwrap();
    /// let header = cal.model().unwrap().export_c("compass", cal.report().unwrap()).unwrap();
    /// assert!(header.contains("static inline compass_real compass_correct(compass_real compass_deg)"));
    /// assert!(header.contains("#ifdef COMPASS_FLOAT"));
    /// ```
    pub fn export_c(&self, prefix: &str, report: &TrainReport) -> Result<String, Error> {
        check_prefix(prefix)?;
        Ok(Export::new(self, report, prefix).header())
    }
}

/// Refuses a prefix that is not a C identifier the header can build names
/// on.
fn check_prefix(prefix: &str) -> Result<(), Error> {
    let refuse = |why: &str| {
        Err(Error::InvalidArgument(format!(
            "prefix {prefix:?} {why}: it must be a C identifier (letters, digits, \
             underscores; a letter first) of at most {MAX_PREFIX_LEN} characters"
        )))
    };
    let Some(first) = prefix.chars().next() else {
        return refuse("is empty");
    };
    if !first.is_ascii_alphabetic() {
        return refuse("does not start with a letter");
    }
    if !prefix
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_')
    {
        return refuse("has a character other than a letter, digit or underscore");
    }
    if prefix.len() > MAX_PREFIX_LEN {
        return refuse("is too long");
    }
    Ok(())
}

/// A double literal that reads back as the same double (Rust prints the
/// shortest such decimal).
fn lit64(x: f64) -> String {
    format!("{x:e}")
}

/// A float literal of `x` rounded to float.
fn lit32(x: f64) -> String {
    format!("{:e}f", x as f32)
}

/// A constant of the header's type: `K(literal)`.
struct Consts<'a>(&'a str);

impl Consts<'_> {
    fn k(&self, x: f64) -> String {
        if x.is_sign_negative() {
            format!("-{}_K({})", self.0, lit64(-x))
        } else {
            format!("{}_K({})", self.0, lit64(x))
        }
    }

    fn list(&self, xs: &[f64]) -> String {
        xs.iter().map(|&x| self.k(x)).collect::<Vec<_>>().join(", ")
    }
}

/// Largest difference, degrees, between a float table (before its
/// rounding to float) and the library's that [`float_cubics`] accepts.
pub(crate) const FLOAT_TABLE_BUDGET_DEG: f64 = 1e-3;

/// The cubics of the float form: the Hermite cubics through every
/// `stride`-th node of `table`, their slopes per (longer) step.
fn strided_cubics(table: &Table, stride: usize) -> Vec<Cubic> {
    let nodes: Vec<[f64; 2]> = table.nodes().step_by(stride).collect();
    debug_assert_eq!(nodes.len(), TABLE_NODES / stride + 1);
    let s = stride as f64;
    nodes
        .windows(2)
        .map(|w| Cubic::hermite(w[0][0], w[0][1] * s, w[1][0], w[1][1] * s))
        .collect()
}

/// The float form's cubics of `table`: through every [`FLOAT_STRIDE`]-th
/// node where that stays within [`FLOAT_TABLE_BUDGET_DEG`] of the library's
/// table (checked at 16 points of each of its intervals), else every
/// second node, else every node (a model that is steep between nodes,
/// such as the paper's network at its seam).
fn float_cubics(table: &Table) -> Vec<Cubic> {
    const POINTS: usize = 16;
    let horner = |c: &Cubic, u: f64| ((c.0[0] * u + c.0[1]) * u + c.0[2]) * u + c.0[3];
    let mut stride = FLOAT_STRIDE;
    while stride > 1 {
        let cubics = strided_cubics(table, stride);
        let rounded: Vec<Cubic> = cubics
            .iter()
            .map(|c| Cubic(c.0.map(|x| x as f32 as f64)))
            .collect();
        let mut worst = 0.0f64;
        for (j, c) in table.cubics.iter().enumerate() {
            for k in 0..POINTS {
                let u = (k as f64 + 0.5) / POINTS as f64;
                let t = (j as f64 + u) / stride as f64;
                let i = j / stride;
                worst = worst.max((horner(&rounded[i], t - i as f64) - horner(c, u)).abs());
            }
        }
        if worst <= FLOAT_TABLE_BUDGET_DEG {
            return cubics;
        }
        stride /= 2;
    }
    strided_cubics(table, 1)
}

/// `static const <type> <name>[N][4] = {...};` for both forms, with the
/// count `N` as `<UPPER>_<LAST WORD OF NAME>_NODES`.
fn table_arrays(out: &mut String, upper: &str, name: &str, table: &Table, what: &str) {
    let macro_name = format!(
        "{upper}_{}_NODES",
        name.rsplit('_').next().unwrap_or(name).to_ascii_uppercase()
    );
    let _ = writeln!(out, "/* {what}: the cubic a u^3 + b u^2 + c u + d on each");
    let _ = writeln!(out, " * interval, u in [0, 1] from its start. */");
    let _ = writeln!(out, "#ifdef {upper}_FLOAT");
    let float = float_cubics(table);
    let _ = writeln!(out, "#define {macro_name} {}", float.len());
    let _ = writeln!(out, "static const float {name}[{macro_name}][4] = {{");
    for c in &float {
        let [a, b, cc, d] = c.0;
        let _ = writeln!(
            out,
            "    {{{}, {}, {}, {}}},",
            lit32(a),
            lit32(b),
            lit32(cc),
            lit32(d)
        );
    }
    let _ = writeln!(out, "}};");
    let _ = writeln!(out, "#else");
    let _ = writeln!(out, "#define {macro_name} {TABLE_NODES}");
    let _ = writeln!(out, "static const double {name}[{macro_name}][4] = {{");
    for c in table.cubics.iter() {
        let [a, b, cc, d] = c.0;
        let _ = writeln!(
            out,
            "    {{{}, {}, {}, {}}},",
            lit64(a),
            lit64(b),
            lit64(cc),
            lit64(d)
        );
    }
    let _ = writeln!(out, "}};");
    let _ = writeln!(out, "#endif\n");
}

/// What the header is generated from.
struct Export<'a> {
    model: &'a TrainedModel,
    report: &'a TrainReport,
    /// The prefix, and in capitals.
    p: &'a str,
    u: String,
}

impl<'a> Export<'a> {
    fn new(model: &'a TrainedModel, report: &'a TrainReport, p: &'a str) -> Self {
        Export {
            model,
            report,
            p,
            u: p.to_ascii_uppercase(),
        }
    }

    /// Replaces `@P` with the prefix and `@U` with it in capitals.
    fn fill(&self, template: &str) -> String {
        template
            .replace("@VERSION", crate::VERSION)
            .replace("@P", self.p)
            .replace("@U", &self.u)
    }

    fn header(&self) -> String {
        let mut out = String::with_capacity(600_000);
        out.push_str(&self.banner());
        out.push_str(&self.fill(PREAMBLE));
        out.push_str(&self.constants());
        let p = self.p;
        if let (true, Ok(t)) = (self.corrects_compass(), self.model.compass_table()) {
            table_arrays(
                &mut out,
                &self.u,
                &format!("{p}_table_compass"),
                t,
                "The correction true - compass of a compass heading x (degrees),\n \
                 * interval j of N at x = j * 360 / N",
            );
        }
        if let Some(kernel) = &self.model.kernel {
            table_arrays(
                &mut out,
                &self.u,
                &format!("{p}_table_field"),
                &kernel.table,
                "The true heading (degrees, before wrapping) of a calibrated field's\n \
                 * direction at diamond angle 4 t / N in [0, 4], interval j of N at t = j",
            );
        }
        out.push_str(&self.fill(HELPERS));
        out.push_str(&self.fill(&self.compass_functions()));
        out.push_str(&self.fill(&self.field_functions()));
        let mut spread = vec![];
        if self.spread().is_some() {
            out.push_str(&self.fill(SPREAD_FUNCTION));
            spread.push("@P_impl_spread2(aux)");
        }
        if self.model.attitude.is_some() {
            out.push_str(&self.fill(ATTITUDE_FUNCTION));
            spread.push("@P_impl_attitude2(roll_deg, pitch_deg)");
        }
        if spread.is_empty() {
            spread.push("@U_K(0.0)");
        }
        out.push_str(&self.fill(&ACCURACY_FUNCTIONS.replace("@SPREAD2", &spread.join(" + "))));
        if self.model.aux_inputs() > 0 {
            out.push_str(&self.fill(AUX_FUNCTIONS));
        }
        out.push_str(&self.fill("#endif /* @U_MAGCAL_H */\n"));
        out
    }

    /// The comment that says what the header is and what it expects.
    fn banner(&self) -> String {
        let r = self.report;
        let mut b = String::new();
        let _ = writeln!(b, "/*");
        let _ = writeln!(
            b,
            " * {}.h: a trained magcal calibration as dependency-free C99.",
            self.p
        );
        let _ = writeln!(
            b,
            " * Generated by magcal {} (TrainedModel::export_c, magcal_export_c): do not",
            crate::VERSION
        );
        let _ = writeln!(
            b,
            " * edit. The export is code: version it with the firmware, and export"
        );
        let _ = writeln!(
            b,
            " * again after every training that should reach the vehicle."
        );
        let _ = writeln!(b, " *");
        let _ = writeln!(b, " * Model: {}.", kind_name(r));
        let _ = writeln!(
            b,
            " * Report: {} samples used, {} rejected as disturbed; out-of-sample error",
            r.samples_used, r.samples_rejected
        );
        let _ = writeln!(
            b,
            " * (cv_rms_deg) {:.3} deg, training RMS {:.3} deg, uncalibrated {:.3} deg,",
            r.cv_rms_deg, r.train_rms_deg, r.uncalibrated_rms_deg
        );
        let _ = writeln!(b, " * offset {:.3} deg.", r.offset_deg);
        if let Some(f) = &r.field {
            let _ = writeln!(
                b,
                " * Field: {:?} form, horizontal strength {:.6}, residual {:.6} ({:.3} deg),",
                f.variant, f.field_strength, f.field_residual, f.field_residual_deg
            );
            let _ = writeln!(
                b,
                " * misfit RMS {:.6}, hard iron [{:.6}, {:.6}, {:.6}].",
                f.misfit_rms, f.hard_iron[0], f.hard_iron[1], f.hard_iron[2]
            );
        }
        b.push_str(&self.fill(BANNER_TAIL));
        b
    }

    /// The model's numbers: flags, the accuracy's, the field kernel's.
    fn constants(&self) -> String {
        let k = Consts(&self.u);
        let r = self.report;
        let mut c = String::new();
        let corrects_compass = self.corrects_compass();
        let _ = writeln!(
            c,
            "/* 1 where @P_correct corrects a compass heading; 0 for a field model whose\n \
             * compass heading does not determine the true heading (@P_correct then\n \
             * returns NaN: use @P_correct_mag). */"
        );
        let _ = writeln!(
            c,
            "#define @U_CORRECTS_COMPASS {}",
            u8::from(corrects_compass)
        );
        let _ = writeln!(
            c,
            "/* 1 for a field model (hard and soft iron through the field kernel). */"
        );
        let _ = writeln!(
            c,
            "#define @U_READS_FIELD {}\n",
            u8::from(self.model.reads_field())
        );
        let _ = writeln!(
            c,
            "/* The accuracy: the out-of-sample error (cv_rms_deg), degrees, and the\n \
             * RMS relative misfit of the clean training readings. */"
        );
        let _ = writeln!(c, "#define @U_CV_RMS_DEG {}", k.k(r.cv_rms_deg));
        let misfit_rms = r.field.map_or(0.0, |f| f.misfit_rms);
        let _ = writeln!(c, "#define @U_MISFIT_RMS {}", k.k(misfit_rms));
        let _ = writeln!(
            c,
            "#define @U_MISFIT_GAIN_DEG {}\n",
            k.k(crate::accuracy::MISFIT_GAIN.to_degrees())
        );
        if let Some(kernel) = &self.model.kernel {
            match &kernel.form {
                Form::Levelled { a, b, c: off, .. } => {
                    let det = (a[0] * a[3] - a[1] * a[2]).abs();
                    let _ = writeln!(
                        c,
                        "/* Levelled field model: the direction A m_h - B t - c of the true\n \
                         * heading, m_h the levelled reading (eq. 1), t = (sin pitch, sin roll);\n \
                         * A = sign(det P) adj P, B = A K, c = A q (row-major). */"
                    );
                    let _ = writeln!(c, "static const @P_real @P_field_a[4] = {{{}}};", k.list(a));
                    let _ = writeln!(c, "static const @P_real @P_field_b[4] = {{{}}};", k.list(b));
                    let _ = writeln!(
                        c,
                        "static const @P_real @P_field_c[2] = {{{}}};",
                        k.list(off)
                    );
                    let _ = writeln!(
                        c,
                        "/* 1 / |det P|: the direction's length over the field's. */"
                    );
                    let _ = writeln!(c, "#define @U_FIELD_INV_DET {}\n", k.k(1.0 / det));
                }
                Form::Body { w, c: off, n } => {
                    let n3 = match &self.model.field {
                        Some(SensorField::Body(m)) => m.n,
                        _ => [n[0], n[1], 0.0],
                    };
                    let norm = (n3[0] * n3[0] + n3[1] * n3[1] + n3[2] * n3[2]).sqrt();
                    let _ = writeln!(
                        c,
                        "/* 3-D field model: the calibrated field v = W m - c (row-major), levelled\n \
                         * (eq. 1) and turned by the declination (nN, nE) of the Earth field n. */"
                    );
                    let _ = writeln!(c, "static const @P_real @P_field_w[9] = {{{}}};", k.list(w));
                    let _ = writeln!(
                        c,
                        "static const @P_real @P_field_c[3] = {{{}}};",
                        k.list(off)
                    );
                    let _ = writeln!(c, "static const @P_real @P_field_n[2] = {{{}}};", k.list(n));
                    let _ = writeln!(c, "/* n's down component and 1 / |n|, for the misfit. */");
                    let _ = writeln!(c, "#define @U_FIELD_N_DOWN {}", k.k(n3[2]));
                    let _ = writeln!(c, "#define @U_FIELD_INV_N {}\n", k.k(1.0 / norm));
                }
            }
        }
        if let Some(aux) = self.model.aux() {
            let per_unit: Vec<f64> = aux.per_unit.iter().flatten().copied().collect();
            let _ = writeln!(
                c,
                "/* The auxiliary inputs the _aux forms take (battery current, throttle:\n \
                 * as trained), and the field per unit of each, x y z in the reading's unit. */"
            );
            let _ = writeln!(c, "#define @U_AUX_INPUTS {}", aux.count());
            let _ = writeln!(
                c,
                "static const @P_real @P_aux_per_unit[{}] = {{{}}};\n",
                per_unit.len(),
                k.list(&per_unit)
            );
        }
        c.push_str(&self.spread_constants(&k));
        c.push_str(&self.attitude_constants(&k));
        self.fill(&c)
    }

    /// The residuals' growth with the attitude ([`ATTITUDE_FUNCTION`]),
    /// where the model keeps one: the training's median attitude, the
    /// squared gain in degrees^2 of heading per rad^2 of departure, and
    /// the kept samples' mean squared departure.
    fn attitude_constants(&self, k: &Consts) -> String {
        let mut c = String::new();
        if let Some(a) = &self.model.attitude {
            let (centre, gain, trained) = a.parts();
            let gain_deg = gain.to_degrees();
            let _ = writeln!(
                c,
                "/* How the training's residuals grew with the attitude's departure from its\n \
                 * median (roll, pitch in degrees): heading variance (deg^2) per rad^2 of\n \
                 * departure beyond the kept samples' mean square (rad^2). */"
            );
            let _ = writeln!(c, "#define @U_ATTITUDE_ROLL_DEG {}", k.k(centre[0]));
            let _ = writeln!(c, "#define @U_ATTITUDE_PITCH_DEG {}", k.k(centre[1]));
            let _ = writeln!(c, "#define @U_ATTITUDE_GAIN2 {}", k.k(gain_deg * gain_deg));
            let _ = writeln!(c, "#define @U_ATTITUDE_TRAINED {}", k.k(trained));
            let _ = writeln!(c, "#define @U_DEG_TO_RAD {}\n", k.k(1f64.to_radians()));
        }
        c
    }

    /// A levelled field model's coefficient covariance and its soft iron,
    /// where the model keeps one (the accuracy where it extrapolates).
    fn spread(&self) -> Option<(&crate::field::Spread, [f64; 4])> {
        match (&self.model.spread, &self.model.field) {
            (Some(s), Some(SensorField::Levelled(m))) => Some((s, m.p)),
            _ => None,
        }
    }

    /// The spread's numbers and its leverage, written out
    /// ([`SPREAD_FUNCTION`]): the quadratic form `a^T N^-1 a` of the design
    /// `a = (cos, sin, 1, tilt terms)` as one sum of its distinct products,
    /// and `M = P^-1 R P^-T`, so that the heading's variance is
    /// `(u_perp^T M u_perp) (a^T N^-1 a)` without a division (the library's
    /// `w = P^-T u_perp`, `w^T R w`, multiplied out).
    fn spread_constants(&self, k: &Consts) -> String {
        let mut c = String::new();
        if let Some((s, p)) = self.spread() {
            let (inverse, tilt, r, trained) = s.parts();
            let names: Vec<&str> = ["c", "s", "1", "aux[2]", "aux[3]"]
                .into_iter()
                .enumerate()
                .filter(|&(j, _)| j < 3 || tilt[j - 3])
                .map(|(_, n)| n)
                .collect();
            let mut terms = vec![];
            for i in 0..names.len() {
                for j in i..names.len() {
                    let coef = inverse[5 * i + j] * if i == j { 1.0 } else { 2.0 };
                    let product: Vec<&str> = [names[i], names[j]]
                        .into_iter()
                        .filter(|&n| n != "1")
                        .collect();
                    terms.push(if product.is_empty() {
                        k.k(coef)
                    } else {
                        format!("{} * {}", k.k(coef), product.join(" * "))
                    });
                }
            }
            let det = p[0] * p[3] - p[1] * p[2];
            let inv = [p[3] / det, -p[1] / det, -p[2] / det, p[0] / det];
            // M = inv R inv^T, R = [[r0, r1], [r1, r2]].
            let ir = [
                inv[0] * r[0] + inv[1] * r[1],
                inv[0] * r[1] + inv[1] * r[2],
                inv[2] * r[0] + inv[3] * r[1],
                inv[2] * r[1] + inv[3] * r[2],
            ];
            let m = [
                ir[0] * inv[0] + ir[1] * inv[1],
                ir[0] * inv[2] + ir[1] * inv[3],
                ir[2] * inv[2] + ir[3] * inv[3],
            ];
            let _ = writeln!(
                c,
                "/* The levelled fit's uncertainty, for the accuracy where it extrapolates:\n \
                 * the leverage a^T N^-1 a of the design a = (cos, sin, 1, tilt terms), the\n \
                 * field's prediction covariance carried to the heading, M = P^-1 R P^-T\n \
                 * (xx, xy, yy), and the heading's variance on average at the training\n \
                 * samples (rad^2). */"
            );
            let _ = writeln!(
                c,
                "#define @U_SPREAD_LEVERAGE(c, s, aux) ({})",
                terms.join(" + ")
            );
            let _ = writeln!(c, "#define @U_SPREAD_M0 {}", k.k(m[0]));
            let _ = writeln!(c, "#define @U_SPREAD_M1 {}", k.k(m[1]));
            let _ = writeln!(c, "#define @U_SPREAD_M2 {}", k.k(m[2]));
            let _ = writeln!(c, "#define @U_SPREAD_TRAINED {}", k.k(trained));
            let _ = writeln!(c, "#define @U_RAD_TO_DEG {}\n", k.k(1f64.to_degrees()));
        }
        c
    }

    /// `@P_correct`: the compass table, or NaN.
    /// Whether `@P_correct` corrects a compass heading: as the library's
    /// `correct` does, which a model with auxiliary inputs refuses (a
    /// compass heading carries none).
    fn corrects_compass(&self) -> bool {
        self.model.compass_table().is_ok() && self.model.aux_inputs() == 0
    }

    fn compass_functions(&self) -> String {
        if self.corrects_compass() {
            COMPASS_CORRECT.to_string()
        } else {
            COMPASS_REFUSED.to_string()
        }
    }

    /// `@P_impl_correct_mag`: levelling and the compass table for a
    /// heading model, the field kernel for a field model.
    fn field_functions(&self) -> String {
        match self.model.kernel.as_ref().map(|k| &k.form) {
            None => ATAN2.to_string(),
            Some(Form::Levelled { .. }) => format!("{FIELD_HEADING}{LEVELLED_MAG}"),
            Some(Form::Body { .. }) => format!("{FIELD_HEADING}{BODY_MAG}"),
        }
    }
}

/// The model's kind in words.
fn kind_name(r: &TrainReport) -> String {
    use crate::config::ModelKind::*;
    let kind = match r.model {
        Auto => "chosen by the samples",
        Network => "logsig network on (cos h, sin h) (ModelKind::Network)",
        Harmonic => "harmonic series (ModelKind::Harmonic)",
        PaperNetwork => "the paper's network (ModelKind::PaperNetwork)",
        Field => "field model: hard and soft iron, then a network (ModelKind::Field)",
        HardSoftIron => "hard and soft iron (ModelKind::HardSoftIron)",
    };
    kind.to_string()
}

const BANNER_TAIL: &str = r#" *
 * Frame: body axes x forward, y right, z down; roll about x, pitch about y
 * (degrees, pitch within [-90, 90]); headings in degrees clockwise from
 * north, results in [0, 360). The magnetometer reading is in the unit of
 * the training samples. Eq. (1): MxH = Mx cos(pitch) + My sin(pitch)
 * sin(roll) + Mz cos(roll) sin(pitch), MyH = My cos(roll) - Mz sin(roll).
 *
 *   @P_real @P_correct(@P_real compass_deg);
 *   @P_real @P_correct_mag(@P_real mx, @P_real my, @P_real mz,
 *                          @P_real roll_deg, @P_real pitch_deg);
 *   @P_real @P_correct_with_accuracy(@P_real compass_deg, @P_real *accuracy_deg);
 *   @P_real @P_correct_mag_with_accuracy(@P_real mx, @P_real my, @P_real mz,
 *       @P_real roll_deg, @P_real pitch_deg, @P_real *accuracy_deg);
 *
 * A model trained with auxiliary inputs (a battery current, a throttle)
 * defines @U_AUX_INPUTS and adds @P_correct_mag_aux and
 * @P_correct_mag_with_accuracy_aux, the same with `const @P_real *aux`
 * (that many values) before the result; @P_correct then returns NaN.
 *
 * Each returns the true heading in [0, 360), or NaN for an input that is
 * not finite, a pitch beyond 90 degrees, a reading with no heading, or
 * (@P_correct) a field model that cannot correct a compass heading
 * (@U_CORRECTS_COMPASS is 0). The accuracy forms also write the heading's
 * estimated accuracy (a standard deviation, degrees) to *accuracy_deg,
 * unless the heading is NaN or accuracy_deg is NULL.
 *
 * Precision: @P_real is double; define @U_FLOAT before the include for
 * float tables and arithmetic (a single-precision FPU such as Cortex-M4F).
 * The double form is within 1e-6 degrees of the library, the float form
 * within 0.01 (tests/export_c.rs).
 *
 * Includes <stdint.h> and <math.h> only. Tables are static const (flash),
 * there is no heap, no mutable state and no recursion: every function is
 * reentrant and may run from any task or interrupt. Build with
 * -fno-math-errno: sqrt (the accuracy) is then the FPU's instruction and
 * no libm routine is linked.
 */

"#;

const PREAMBLE: &str = r#"#ifndef @U_MAGCAL_H
#define @U_MAGCAL_H

#include <stdint.h>
#include <math.h>

/* The magcal version that generated this header. */
#define @U_MAGCAL_VERSION "@VERSION"

#ifdef @U_FLOAT
typedef float @P_real;
#define @U_K(x) x##f
#define @U_FABS fabsf
#define @U_SQRT sqrtf
#else
typedef double @P_real;
#define @U_K(x) x
#define @U_FABS fabs
#define @U_SQRT sqrt
#endif

"#;

const HELPERS: &str = r#"/* fmod(deg, 360) of a finite angle beyond a turn, exactly, without the
 * library: binary long division by 360 * 2^k (each subtraction is exact,
 * the remainder lying within [m, 2m) of the divisor m). */
static inline @P_real @P_impl_mod360(@P_real deg)
{
    @P_real r = @U_FABS(deg), m = @U_K(360.0);
    while (m * @U_K(2.0) <= r) {
        m *= @U_K(2.0);
    }
    while (m >= @U_K(360.0)) {
        if (r >= m) {
            r -= m;
        }
        m *= @U_K(0.5);
    }
    return deg < @U_K(0.0) ? -r : r;
}

/* An angle in degrees (finite) wrapped to [0, 360). */
static inline @P_real @P_impl_wrap360(@P_real deg)
{
    @P_real r;
    if (deg >= @U_K(0.0) && deg < @U_K(360.0)) {
        return deg + @U_K(0.0);
    }
    if (deg >= @U_K(-360.0) && deg < @U_K(0.0)) {
        r = deg + @U_K(360.0);
        return r >= @U_K(360.0) ? @U_K(0.0) : r;
    }
    if (deg >= @U_K(360.0) && deg < @U_K(720.0)) {
        return deg - @U_K(360.0);
    }
    r = @P_impl_mod360(deg);
    if (r < @U_K(0.0)) {
        r += @U_K(360.0);
    }
    return r >= @U_K(360.0) ? @U_K(0.0) : r;
}

/* The sine and cosine of an angle in degrees (finite): reduced to [-45, 45]
 * about the nearest multiple of 90, then the Taylor series. */
static inline void @P_impl_sincos_deg(@P_real deg, @P_real *s, @P_real *c)
{
    @P_real x, y, sx, cx;
    uint32_t q;
    int32_t quadrant;
    if (@U_FABS(deg) > @U_K(360.0)) {
        deg = @P_impl_mod360(deg);
    }
    quadrant = (int32_t)(deg * @U_K(1.1111111111111112e-2) + (deg < @U_K(0.0) ? @U_K(-0.5) : @U_K(0.5)));
    x = (deg - (@P_real)quadrant * @U_K(90.0)) * @U_K(1.7453292519943295e-2);
    y = x * x;
#ifdef @U_FLOAT
    sx = x * (1.0f - y * (1.6666667e-1f - y * (8.3333333e-3f - y * (1.9841270e-4f - y * 2.7557319e-6f))));
    cx = 1.0f - y * (0.5f - y * (4.1666668e-2f - y * (1.3888889e-3f - y * (2.4801587e-5f - y * 2.7557319e-7f))));
#else
    sx = x * (1.0 - y * (1.0 / 6.0 - y * (1.0 / 120.0 - y * (1.0 / 5040.0 - y * (1.0 / 362880.0
        - y * (1.0 / 39916800.0 - y * (1.0 / 6227020800.0 - y * (1.0 / 1307674368000.0))))))));
    cx = 1.0 - y * (0.5 - y * (1.0 / 24.0 - y * (1.0 / 720.0 - y * (1.0 / 40320.0 - y * (1.0 / 3628800.0
        - y * (1.0 / 479001600.0 - y * (1.0 / 87178291200.0 - y * (1.0 / 20922789888000.0))))))));
#endif
    q = (uint32_t)quadrant & 3u;
    if (q == 0u) {
        *s = sx;
        *c = cx;
    } else if (q == 1u) {
        *s = cx;
        *c = -sx;
    } else if (q == 2u) {
        *s = -sx;
        *c = -cx;
    } else {
        *s = -cx;
        *c = sx;
    }
}

"#;

const COMPASS_CORRECT: &str = r#"/* The compass table at heading x (finite): x plus the correction, wrapped. */
static inline @P_real @P_impl_compass(@P_real x)
{
    @P_real t, u;
    int32_t i;
    x = @P_impl_wrap360(x);
    t = x * ((@P_real)@U_COMPASS_NODES / @U_K(360.0));
    i = (int32_t)t;
    if (i > @U_COMPASS_NODES - 1) {
        i = @U_COMPASS_NODES - 1;
    }
    u = t - (@P_real)i;
    return @P_impl_wrap360(x + (((@P_table_compass[i][0] * u + @P_table_compass[i][1]) * u
        + @P_table_compass[i][2]) * u + @P_table_compass[i][3]));
}

/* The true heading of a compass heading, degrees; NaN if it is not finite. */
static inline @P_real @P_correct(@P_real compass_deg)
{
    if (!isfinite(compass_deg)) {
        return (@P_real)NAN;
    }
    return @P_impl_compass(compass_deg);
}

"#;

const COMPASS_REFUSED: &str = r#"/* NaN: this field model's compass heading does not determine the true
 * heading (the hard iron outweighs the Earth's field); use @P_correct_mag. */
static inline @P_real @P_correct(@P_real compass_deg)
{
    (void)compass_deg;
    return (@P_real)NAN;
}

"#;

const ATAN2: &str = r#"/* atan2(y, x) in radians for finite x, y, not both zero: one division
 * reduces the angle to |t| <= tan(pi / 8) about 0 or 45 degrees, then
 * fdlibm's atan polynomial (s_atan.c: Copyright (C) 1993 by Sun
 * Microsystems, Inc. All rights reserved. Developed at SunSoft, a Sun
 * Microsystems, Inc. business. Permission to use, copy, modify, and
 * distribute this software is freely granted, provided that this notice
 * is preserved). */
static inline @P_real @P_impl_atan2(@P_real y, @P_real x)
{
    @P_real ax = @U_FABS(x), ay = @U_FABS(y), small, large, num, den, base, t, z, w, s1, s2, a;
    int upper;
    if (ay > ax) {
        small = ax;
        large = ay;
    } else {
        small = ay;
        large = ax;
    }
    upper = small > @U_K(4.1421356237309503e-1) * large;
    if (upper) {
        num = small - large;
        den = small + large;
        base = @U_K(7.853981633974483e-1);
    } else {
        num = small;
        den = large;
        base = @U_K(0.0);
    }
    t = den == @U_K(0.0) ? @U_K(0.0) : num / den;
    z = t * t;
    w = z * z;
    s1 = z * (@U_K(3.333333333333293e-1) + w * (@U_K(1.4285714272503466e-1) + w * (@U_K(9.090887133436507e-2)
        + w * (@U_K(6.661073137387531e-2) + w * (@U_K(4.9768779946159324e-2) + w * @U_K(1.6285820115365782e-2))))));
    s2 = w * (@U_K(-1.9999999999876483e-1) + w * (@U_K(-1.1111110405462356e-1) + w * (@U_K(-7.69187620504483e-2)
        + w * (@U_K(-5.8335701337905735e-2) + w * @U_K(-3.6531572744216916e-2)))));
    a = base + (t - t * (s1 + s2));
    if (ay > ax) {
        a = @U_K(1.5707963267948966) - a;
    }
    if (signbit(x)) {
        a = @U_K(3.141592653589793) - a;
    }
    return signbit(y) ? -a : a;
}

/* A heading model's correct_mag: the compass heading of the levelled
 * reading (eq. 1 and 2) through the compass table; NaN for an input that
 * is not finite, a pitch beyond 90 degrees or a zero horizontal field.
 * The misfit is 0 (a heading model does not see the field). */
static inline @P_real @P_impl_correct_mag(@P_real mx, @P_real my, @P_real mz,
    @P_real roll_deg, @P_real pitch_deg, @P_real *misfit, @P_real *aux)
{
    @P_real sr, cr, sp, cp, x, y;
    (void)aux;
    if (!(isfinite(mx) && isfinite(my) && isfinite(mz) && isfinite(roll_deg)
          && isfinite(pitch_deg)) || @U_FABS(pitch_deg) > @U_K(90.0)) {
        return (@P_real)NAN;
    }
    @P_impl_sincos_deg(roll_deg, &sr, &cr);
    @P_impl_sincos_deg(pitch_deg, &sp, &cp);
    x = mx * cp + my * sp * sr + mz * cr * sp;
    y = my * cr - mz * sr;
    if (!(isfinite(x) && isfinite(y)) || (x == @U_K(0.0) && y == @U_K(0.0))) {
        return (@P_real)NAN;
    }
    *misfit = @U_K(0.0);
    return @P_impl_compass(@P_impl_wrap360(@P_impl_atan2(-y, x) * @U_K(5.729577951308232e1)));
}

"#;

const FIELD_HEADING: &str = r#"/* The true heading, degrees in [0, 360), of the direction (x, y) of a
 * calibrated field (counterclockwise from x, as atan2(y, x)), through the
 * field table at its diamond angle 2 - sign(y) (1 + x / (|x| + |y|)) in
 * [0, 4]; NaN where |x| + |y| is zero or overflows. */
static inline @P_real @P_impl_field_heading(@P_real x, @P_real y)
{
    const @P_real quarter = (@P_real)(@U_FIELD_NODES / 4);
    @P_real length = @U_FABS(x) + @U_FABS(y), q_y, t, u;
    int32_t whole;
    uint32_t i;
    if (!(length > @U_K(0.0) && isfinite(length))) {
        return (@P_real)NAN;
    }
    q_y = signbit(y) ? -quarter : quarter;
    t = -q_y * (x / length) + (@U_K(2.0) * quarter - q_y);
    whole = (int32_t)t;
    i = (uint32_t)whole & (uint32_t)(@U_FIELD_NODES - 1);
    u = t - (@P_real)whole;
    return @P_impl_wrap360((@P_table_field[i][2] * u + @P_table_field[i][3])
        + u * u * (@P_table_field[i][0] * u + @P_table_field[i][1]));
}

"#;

const LEVELLED_MAG: &str = r#"/* A levelled field model's correct_mag, and the reading's relative misfit
 * |(|direction| / |det P|) - 1| from the fitted field. */
static inline @P_real @P_impl_correct_mag(@P_real mx, @P_real my, @P_real mz,
    @P_real roll_deg, @P_real pitch_deg, @P_real *misfit, @P_real *aux)
{
    @P_real sr, cr, sp, cp, lx, ly, tx, ty, x, y;
    if (!(isfinite(mx) && isfinite(my) && isfinite(mz) && isfinite(roll_deg)
          && isfinite(pitch_deg)) || @U_FABS(pitch_deg) > @U_K(90.0)) {
        return (@P_real)NAN;
    }
    @P_impl_sincos_deg(roll_deg, &sr, &cr);
    @P_impl_sincos_deg(pitch_deg, &sp, &cp);
    /* Eq. (1), then A m_h - (B t + c) row by row. */
    lx = mx * cp + sp * (my * sr + mz * cr);
    ly = my * cr - mz * sr;
    tx = @P_field_b[0] * sp + (@P_field_b[1] * sr + @P_field_c[0]);
    ty = @P_field_b[2] * sp + (@P_field_b[3] * sr + @P_field_c[1]);
    x = @P_field_a[0] * lx + (@P_field_a[1] * ly - tx);
    y = @P_field_a[2] * lx + (@P_field_a[3] * ly - ty);
    *misfit = @U_FABS(@U_SQRT(x * x + y * y) * @U_FIELD_INV_DET - @U_K(1.0));
    /* For the accuracy: the linear fit's direction and the tilt terms. */
    aux[0] = x;
    aux[1] = y;
    aux[2] = sp;
    aux[3] = sr;
    if (x == @U_K(0.0) && y == @U_K(0.0)) {
        x = @U_K(1.0);
    }
    return @P_impl_field_heading(x, y);
}

"#;

const BODY_MAG: &str = r#"/* A 3-D field model's correct_mag, and the reading's relative misfit from
 * the fitted Earth field: its magnitude's and its dip's, in quadrature. */
static inline @P_real @P_impl_correct_mag(@P_real mx, @P_real my, @P_real mz,
    @P_real roll_deg, @P_real pitch_deg, @P_real *misfit, @P_real *aux)
{
    @P_real sr, cr, sp, cp, v0, v1, v2, lx, ly, x, y, magnitude, dip;
    (void)aux;
    if (!(isfinite(mx) && isfinite(my) && isfinite(mz) && isfinite(roll_deg)
          && isfinite(pitch_deg)) || @U_FABS(pitch_deg) > @U_K(90.0)) {
        return (@P_real)NAN;
    }
    @P_impl_sincos_deg(roll_deg, &sr, &cr);
    @P_impl_sincos_deg(pitch_deg, &sp, &cp);
    v0 = @P_field_w[0] * mx + (@P_field_w[1] * my + (@P_field_w[2] * mz - @P_field_c[0]));
    v1 = @P_field_w[3] * mx + (@P_field_w[4] * my + (@P_field_w[5] * mz - @P_field_c[1]));
    v2 = @P_field_w[6] * mx + (@P_field_w[7] * my + (@P_field_w[8] * mz - @P_field_c[2]));
    /* Eq. (1) of v, then the compass direction (lx, -ly) turned by the
     * declination. */
    lx = v0 * cp + sp * (v1 * sr + v2 * cr);
    ly = v1 * cr - v2 * sr;
    x = lx * @P_field_n[0] + ly * @P_field_n[1];
    y = lx * @P_field_n[1] - ly * @P_field_n[0];
    magnitude = @U_SQRT(v0 * v0 + v1 * v1 + v2 * v2) * @U_FIELD_INV_N - @U_K(1.0);
    dip = ((v1 * sr + v2 * cr) * cp - v0 * sp - @U_FIELD_N_DOWN) * @U_FIELD_INV_N;
    *misfit = @U_SQRT(magnitude * magnitude + dip * dip);
    if (x == @U_K(0.0) && y == @U_K(0.0)) {
        x = @U_K(1.0);
    }
    return @P_impl_field_heading(x, y);
}

"#;

const SPREAD_FUNCTION: &str = r#"/* The square (degrees^2) of the levelled fit's own uncertainty at the
 * reading's heading beyond its mean at the training samples: zero where the
 * training's samples were, growing where the fit extrapolates. `aux` is
 * what @P_impl_correct_mag leaves: the linear fit's direction (x, y) and
 * the tilt terms (sin pitch, sin roll). */
static inline @P_real @P_impl_spread2(const @P_real *aux)
{
    @P_real r2 = aux[0] * aux[0] + aux[1] * aux[1], inv, c, s, leverage, var, excess;
    if (!(r2 > @U_K(0.0))) {
        return @U_K(0.0);
    }
    inv = @U_K(1.0) / @U_SQRT(r2);
    c = aux[0] * inv;
    s = aux[1] * inv;
    leverage = @U_SPREAD_LEVERAGE(c, s, aux);
    /* u_perp^T M u_perp, u_perp = (-sin, cos). */
    var = (@U_SPREAD_M0 * s * s - @U_K(2.0) * @U_SPREAD_M1 * s * c + @U_SPREAD_M2 * c * c)
          * (leverage > @U_K(0.0) ? leverage : @U_K(0.0));
    excess = var - @U_SPREAD_TRAINED;
    if (!(excess > @U_K(0.0))) {
        return @U_K(0.0);
    }
    excess = @U_SQRT(excess) * @U_RAD_TO_DEG;
    return excess * excess;
}

"#;

const ATTITUDE_FUNCTION: &str = r#"/* The square (degrees^2) of the heading error the training's residuals
 * showed at the reading's departure from their median attitude (an
 * accelerometer pulled by a turn), beyond what the kept samples had. */
static inline @P_real @P_impl_attitude2(@P_real roll_deg, @P_real pitch_deg)
{
    @P_real dr = (roll_deg - @U_ATTITUDE_ROLL_DEG) * @U_DEG_TO_RAD;
    @P_real dp = (pitch_deg - @U_ATTITUDE_PITCH_DEG) * @U_DEG_TO_RAD;
    @P_real excess = dr * dr + dp * dp - @U_ATTITUDE_TRAINED;
    return excess > @U_K(0.0) ? @U_ATTITUDE_GAIN2 * excess : @U_K(0.0);
}

"#;

const ACCURACY_FUNCTIONS: &str = r#"/* The true heading of a raw body-frame magnetometer reading (x forward,
 * y right, z down) at roll and pitch in degrees; NaN where the library's
 * correct_mag fails. */
static inline @P_real @P_correct_mag(@P_real mx, @P_real my, @P_real mz,
    @P_real roll_deg, @P_real pitch_deg)
{
    @P_real misfit, aux[4];
    return @P_impl_correct_mag(mx, my, mz, roll_deg, pitch_deg, &misfit, aux);
}

/* The accuracy, degrees, of a heading whose reading lies `misfit` (relative)
 * from the fitted field: the out-of-sample error and the misfit beyond the
 * training readings', in quadrature, at most 180. */
static inline @P_real @P_impl_accuracy(@P_real misfit, @P_real spread2)
{
    @P_real excess2 = misfit * misfit - @U_MISFIT_RMS * @U_MISFIT_RMS, extra, a;
    extra = excess2 > @U_K(0.0) ? @U_MISFIT_GAIN_DEG * @U_SQRT(excess2) : @U_K(0.0);
    a = @U_SQRT(@U_CV_RMS_DEG * @U_CV_RMS_DEG + extra * extra + spread2);
    return a < @U_K(180.0) ? a : @U_K(180.0);
}

/* @P_correct, and the heading's accuracy (the calibration's out-of-sample
 * error: a compass heading carries no field to check) into *accuracy_deg. */
static inline @P_real @P_correct_with_accuracy(@P_real compass_deg, @P_real *accuracy_deg)
{
    @P_real heading = @P_correct(compass_deg);
    if (accuracy_deg && !isnan(heading)) {
        *accuracy_deg = @P_impl_accuracy(@U_K(0.0), @U_K(0.0));
    }
    return heading;
}

/* @P_correct_mag, and the heading's accuracy into *accuracy_deg. */
static inline @P_real @P_correct_mag_with_accuracy(@P_real mx, @P_real my, @P_real mz,
    @P_real roll_deg, @P_real pitch_deg, @P_real *accuracy_deg)
{
    @P_real misfit = @U_K(0.0), aux[4];
    @P_real heading = @P_impl_correct_mag(mx, my, mz, roll_deg, pitch_deg, &misfit, aux);
    if (accuracy_deg && !isnan(heading)) {
        *accuracy_deg = @P_impl_accuracy(misfit, @SPREAD2);
    }
    return heading;
}

"#;

const AUX_FUNCTIONS: &str = r#"/* @P_correct_mag and @P_correct_mag_with_accuracy of a reading with the
 * model's @U_AUX_INPUTS auxiliary inputs aux[0..@U_AUX_INPUTS), their field taken
 * off the reading first (magcal_correct_mag_aux); the plain forms take a
 * reading without it. */
static inline void @P_impl_compensate(@P_real *mx, @P_real *my, @P_real *mz,
    const @P_real *aux)
{
    int k;
    for (k = 0; k < @U_AUX_INPUTS; k++) {
        *mx -= @P_aux_per_unit[3 * k] * aux[k];
        *my -= @P_aux_per_unit[3 * k + 1] * aux[k];
        *mz -= @P_aux_per_unit[3 * k + 2] * aux[k];
    }
}

static inline @P_real @P_correct_mag_aux(@P_real mx, @P_real my, @P_real mz,
    @P_real roll_deg, @P_real pitch_deg, const @P_real *aux)
{
    @P_impl_compensate(&mx, &my, &mz, aux);
    return @P_correct_mag(mx, my, mz, roll_deg, pitch_deg);
}

static inline @P_real @P_correct_mag_with_accuracy_aux(@P_real mx, @P_real my, @P_real mz,
    @P_real roll_deg, @P_real pitch_deg, const @P_real *aux, @P_real *accuracy_deg)
{
    @P_impl_compensate(&mx, &my, &mz, aux);
    return @P_correct_mag_with_accuracy(mx, my, mz, roll_deg, pitch_deg, accuracy_deg);
}

"#;

#[cfg(test)]
mod tests {
    use super::*;

    fn network(w: f64) -> TrainedModel {
        TrainedModel::new(
            serde_json::from_value(serde_json::json!({
                "kind": "network",
                "offset_deg": 12.5,
                "network": {
                    "w_cos": [w, -2.5],
                    "w_sin": [-1.0, 2.0],
                    "b_hidden": [0.2, -0.5],
                    "v": [0.6, -0.9],
                    "c": -0.1
                }
            }))
            .unwrap(),
        )
    }

    /// A smooth model keeps every fourth node; one that swings between
    /// neighbouring nodes keeps them all, and then the float cubics are
    /// the library's rounded.
    #[test]
    fn the_float_table_thins_only_where_the_model_allows() {
        let smooth = network(3.0);
        assert_eq!(
            float_cubics(&smooth.table).len(),
            TABLE_NODES / FLOAT_STRIDE
        );
        // Neurons of weight 3000 switch within a fraction of a node step.
        let steep = network(3000.0);
        let cubics = float_cubics(&steep.table);
        assert!(
            cubics.len() > TABLE_NODES / FLOAT_STRIDE,
            "{}",
            cubics.len()
        );
        let mut swinging = network(3.0);
        let step = 360.0 / TABLE_NODES as f64;
        let nodes: Vec<[f64; 2]> = (0..=TABLE_NODES)
            .map(|j| [if j % 2 == 0 { 1.0 } else { -1.0 }, 50.0 * step])
            .collect();
        swinging.table = Table::from_nodes(&nodes);
        let cubics = float_cubics(&swinging.table);
        assert_eq!(cubics.len(), TABLE_NODES);
        for (c, library) in cubics.iter().zip(swinging.table.cubics.iter()) {
            assert_eq!(c, library);
        }
    }

    #[test]
    fn prefixes_are_c_identifiers() {
        for good in ["compass", "Mag2", "a", "nav_compass_1", &"x".repeat(32)] {
            assert!(check_prefix(good).is_ok(), "{good}");
        }
        for bad in [
            "",
            "_compass",
            "2mag",
            "com pass",
            "mag-1",
            "mäg",
            &"x".repeat(33),
        ] {
            assert!(
                matches!(check_prefix(bad), Err(Error::InvalidArgument(_))),
                "{bad}"
            );
        }
    }

    #[test]
    fn literals_read_back_as_the_same_number() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -2.5e-300,
            1.0 / 3.0,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
        ] {
            assert_eq!(
                lit64(x).parse::<f64>().unwrap().to_bits(),
                x.to_bits(),
                "{x}"
            );
            if (x as f32).is_infinite() {
                continue; // tables and constants are checked far below
            }
            let f = lit32(x);
            assert!(f.ends_with('f'));
            let back: f32 = f.trim_end_matches('f').parse().unwrap();
            assert_eq!(back.to_bits(), (x as f32).to_bits(), "{x}");
        }
    }
}
