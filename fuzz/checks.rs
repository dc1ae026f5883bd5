//! What the fuzz targets check, shared with the stable test that replays
//! their corpus (`tests/fuzz_corpus.rs`): one copy of each invariant.
#![allow(dead_code)]

use std::ffi::{c_char, CStr};
use std::ptr::{null, null_mut};
use std::thread::JoinHandle;

use magcal::ffi::*;
use magcal::Calibrator;

/// Headings round the circle and beyond, to correct after a load.
fn probe_headings() -> impl Iterator<Item = f64> {
    (0..1440)
        .map(|k| k as f64 * 0.25 - 0.125)
        .chain([-1e9, 1e12, -0.0])
}

/// Arbitrary bytes as a model file: refused, or a model that corrects
/// every heading to a finite one in `[0, 360)` and saves and loads to the
/// same model and report.
pub fn model_bytes(data: &[u8]) {
    let Ok(cal) = Calibrator::from_bytes(data) else {
        return;
    };
    for h in probe_headings() {
        let t = cal.correct(h).expect("a loaded model corrects");
        assert!((0.0..360.0).contains(&t), "{h} -> {t}");
    }
    let bytes = cal.to_bytes().expect("a loaded model saves");
    let again = Calibrator::from_bytes(&bytes).expect("a saved model loads");
    assert_eq!(again.model(), cal.model());
    assert_eq!(again.report(), cal.report());
}

/// Reads the input a few bytes at a time; zeros once it runs out.
struct Input<'a>(&'a [u8]);

impl Input<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }

    fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }

    /// A heading-like number, or now and then one that is not finite or
    /// is extreme.
    fn f64(&mut self) -> f64 {
        match self.u8() {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => f64::MAX,
            4 => -1e300,
            b => b as f64 * 1.5 - 20.0 + self.u8() as f64 / 256.0,
        }
    }

    fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

fn assert_status(st: MagcalStatus) {
    assert!(
        (MAGCAL_STATUS_OK..=MAGCAL_STATUS_PANIC).contains(&st),
        "status {st}"
    );
    assert_ne!(st, MAGCAL_STATUS_PANIC, "{}", message());
    let m = message();
    assert_eq!(
        st == MAGCAL_STATUS_OK,
        m.is_empty(),
        "status {st}, message {m:?}"
    );
}

fn message() -> String {
    // SAFETY: never NULL, NUL-terminated, valid until the next call here.
    unsafe { CStr::from_ptr(magcal_last_error_message()) }
        .to_string_lossy()
        .into_owned()
}

/// A report as `MAGCAL_REPORT_INIT` makes it, its numbers set to 7 so
/// that a write shows.
fn empty_report() -> MagcalReport {
    // SAFETY: MagcalReport is plain integers, floats and arrays of them
    // (repr(C)): all-zero bytes are a valid value.
    let mut r: MagcalReport = unsafe { std::mem::zeroed() };
    r.struct_size = std::mem::size_of::<MagcalReport>();
    r.samples_used = 7;
    r.samples_rejected = 7;
    r.train_rms_deg = 7.0;
    r.offset_deg = 7.0;
    r.cv_rms_deg = 7.0;
    r
}

/// Most handles a sequence keeps.
const HANDLES: usize = 3;
/// Most samples a sequence adds per handle, and trainings per sequence, to
/// keep one input fast.
const MAX_SAMPLES: usize = 400;
const MAX_TRAININGS: usize = 2;
/// Every configuration's `max_iterations`: a training cut short still
/// runs every stage (gates, robust fit, cross-validation, publishing) on
/// its own thread beside the calls, in a few milliseconds instead of
/// tens, so that the fuzzer runs thousands of inputs a minute rather
/// than hundreds.
const FUZZ_ITERATIONS: u32 = 8;
/// Background refits every this many samples (times 0, 1 or 2): a few
/// within [`MAX_SAMPLES`].
const FUZZ_RETRAIN_EVERY: u64 = 100;

/// A handle for a training thread: the C API lets every call but
/// `magcal_free` run beside any other on one handle.
struct Shared(*mut MagcalCalibrator);
// SAFETY: as above; the sequence joins the thread before it frees the handle.
unsafe impl Send for Shared {}

/// Waits for a slot's training thread, if any (before its handle is freed).
fn join(trainer: &mut Option<JoinHandle<()>>) {
    if let Some(t) = trainer.take() {
        if let Err(panic) = t.join() {
            std::panic::resume_unwind(panic);
        }
    }
}

/// Arbitrary bytes as a sequence of C calls on a few handles (a slot may
/// be NULL), a training on a thread of its own running beside the calls
/// that follow it: every call returns a documented status with the
/// message to match, writes its out-parameters only on success, and a
/// handle that corrects gives finite headings in `[0, 360)`.
pub fn c_calls(data: &[u8]) {
    let mut input = Input(data);
    let mut handles: [*mut MagcalCalibrator; HANDLES] = [null_mut(); HANDLES];
    let mut trainers: [Option<JoinHandle<()>>; HANDLES] = [None, None, None];
    // Whether a slot's configuration may schedule trainings of its own.
    let mut schedules = [false; HANDLES];
    let mut added = [0usize; HANDLES];
    let mut trainings = 0;
    let mut steps = 0;
    while !input.is_empty() && steps < 200 {
        steps += 1;
        let op = input.u8() % 16;
        let slot = input.u8() as usize % HANDLES;
        let cal = handles[slot];
        // SAFETY (every call below): `cal` is NULL or a live handle of
        // ours (a training thread may use it too, and is joined before it
        // is freed); every other pointer is NULL or points to storage of
        // the stated size that lives through the call.
        unsafe {
            match op {
                0 => {
                    let mut cfg = magcal_config_default();
                    match input.u8() % 9 {
                        0 => {}
                        7 => {
                            cfg.warm_start = input.u32() % 3;
                            // Background refits, now and then out of range
                            // (3) or without retrain_every (refused).
                            cfg.retrain_in_background = input.u32() % 4;
                            cfg.retrain_every = (input.u32() % 3) as u64 * FUZZ_RETRAIN_EVERY;
                        }
                        1 => cfg.hidden_neurons = input.u32() % 80,
                        2 => cfg.max_samples = input.u32() % 3000,
                        3 => cfg.model = input.u32() % 7,
                        4 => cfg.harmonic_order = input.u32() % 40,
                        5 => cfg.weight_decay = input.f64(),
                        6 => cfg.max_gap_deg = input.f64(),
                        // Within the struct: a larger struct_size says the
                        // caller's struct is larger, and the library reads it.
                        _ => {
                            cfg.struct_size =
                                input.u32() as usize % (std::mem::size_of::<MagcalConfig>() + 1)
                        }
                    }
                    cfg.restarts = 1 + input.u32() % 3;
                    cfg.max_iterations = FUZZ_ITERATIONS;
                    let mut out = null_mut();
                    let st = magcal_new(&cfg, &mut out);
                    assert_status(st);
                    assert_eq!(st == MAGCAL_STATUS_OK, !out.is_null());
                    if !out.is_null() {
                        join(&mut trainers[slot]);
                        magcal_free(handles[slot]);
                        handles[slot] = out;
                        added[slot] = 0;
                        schedules[slot] = cfg.retrain_every > 0;
                    }
                }
                1 => {
                    let (c, r) = (input.f64(), input.f64());
                    if added[slot] < MAX_SAMPLES {
                        assert_status(magcal_add_sample(cal, c, r));
                        added[slot] += 1;
                    }
                }
                2 => {
                    // A sweep of the circle with a smooth error: trainable.
                    let n = (input.u8() as usize * 4).min(MAX_SAMPLES - added[slot]);
                    let (bias, swing) = (input.f64(), input.u8() as f64 / 16.0);
                    let reference: Vec<f64> = (0..n).map(|i| i as f64 * 360.0 / n as f64).collect();
                    let compass: Vec<f64> = reference
                        .iter()
                        .map(|&t| t - bias + swing * t.to_radians().sin())
                        .collect();
                    let p = if n == 0 && input.u8() % 2 == 0 {
                        null()
                    } else {
                        compass.as_ptr()
                    };
                    let st = magcal_add_samples(cal, p, reference.as_ptr(), n);
                    assert_status(st);
                    if st == MAGCAL_STATUS_OK {
                        added[slot] += n;
                    }
                }
                3 => {
                    if trainings < MAX_TRAININGS {
                        trainings += 1;
                        let mut report = empty_report();
                        let before = report;
                        let st = magcal_train(cal, &mut report);
                        assert_status(st);
                        if st != MAGCAL_STATUS_OK {
                            assert_eq!(report, before);
                        }
                    }
                }
                4 => {
                    let mut h = -7.0;
                    let st = magcal_correct(cal, input.f64(), &mut h);
                    assert_status(st);
                    if st == MAGCAL_STATUS_OK {
                        assert!((0.0..360.0).contains(&h), "{h}");
                    } else {
                        assert_eq!(h, -7.0);
                    }
                }
                5 => {
                    let n = input.u8() as usize % 16;
                    let inp: Vec<f64> = (0..n).map(|_| input.f64()).collect();
                    let mut out = vec![-7.0; n];
                    let st = magcal_correct_batch(cal, inp.as_ptr(), out.as_mut_ptr(), n);
                    assert_status(st);
                    for &h in &out {
                        if st == MAGCAL_STATUS_OK {
                            assert!((0.0..360.0).contains(&h), "{h}");
                        } else {
                            assert_eq!(h, -7.0);
                        }
                    }
                }
                6 => {
                    // Size query, a short buffer, the whole buffer, loaded
                    // back into another slot.
                    let mut need = 0usize;
                    let st = magcal_save_to_buffer(cal, null_mut(), 0, &mut need);
                    assert_status(st);
                    if st == MAGCAL_STATUS_OK {
                        let mut buf = vec![0u8; need];
                        let mut written = 0;
                        if need > 0 {
                            let st = magcal_save_to_buffer(
                                cal,
                                buf.as_mut_ptr().cast::<c_char>(),
                                need - 1,
                                &mut written,
                            );
                            assert_eq!(st, MAGCAL_STATUS_BUFFER_TOO_SMALL);
                            assert!(buf.iter().all(|&b| b == 0));
                        }
                        let st = magcal_save_to_buffer(
                            cal,
                            buf.as_mut_ptr().cast::<c_char>(),
                            need,
                            &mut written,
                        );
                        assert_status(st);
                        assert_eq!(written, need);
                        let mut out = null_mut();
                        let st = magcal_load_from_buffer(buf.as_ptr().cast(), need, &mut out);
                        assert_eq!(st, MAGCAL_STATUS_OK, "{}", message());
                        let other = (slot + 1) % HANDLES;
                        join(&mut trainers[other]);
                        magcal_free(handles[other]);
                        handles[other] = out;
                        added[other] = 0;
                        schedules[other] = schedules[slot];
                    }
                }
                7 => {
                    // The rest of the input as a model buffer (maybe NULL).
                    let rest = input.0;
                    input.0 = &[];
                    let mut out = null_mut();
                    let p = if rest.is_empty() {
                        null()
                    } else {
                        rest.as_ptr().cast()
                    };
                    let st = magcal_load_from_buffer(p, rest.len(), &mut out);
                    assert_status(st);
                    assert_eq!(st == MAGCAL_STATUS_OK, !out.is_null());
                    if !out.is_null() {
                        for h in probe_headings() {
                            let mut t = -7.0;
                            assert_eq!(magcal_correct(out, h, &mut t), MAGCAL_STATUS_OK);
                            assert!((0.0..360.0).contains(&t), "{h} -> {t}");
                        }
                        join(&mut trainers[slot]);
                        magcal_free(handles[slot]);
                        handles[slot] = out;
                        added[slot] = 0;
                        schedules[slot] = true;
                    }
                }
                8 => {
                    join(&mut trainers[slot]);
                    magcal_free(cal);
                    handles[slot] = null_mut();
                    added[slot] = 0;
                }
                9 => {
                    assert_status(magcal_clear_samples(cal));
                    if !cal.is_null() {
                        added[slot] = 0;
                        assert_eq!(magcal_sample_count(cal), 0);
                    }
                }
                10 => {
                    let mut report = empty_report();
                    let before = report;
                    let st = magcal_get_report(cal, &mut report);
                    assert_status(st);
                    if st != MAGCAL_STATUS_OK {
                        assert_eq!(report, before);
                    }
                    // The last training's outcome: a status a training
                    // gives, its message, and no more trainings than were
                    // called (unless the config schedules some).
                    let (mut last, mut text, mut count) = (-1, null(), u64::MAX);
                    let st = magcal_last_training(cal, &mut last, &mut text, &mut count);
                    assert_eq!(st == MAGCAL_STATUS_OK, !cal.is_null());
                    if st == MAGCAL_STATUS_OK {
                        assert!(
                            [
                                MAGCAL_STATUS_OK,
                                MAGCAL_STATUS_INSUFFICIENT_DATA,
                                MAGCAL_STATUS_TRAINING_FAILED
                            ]
                            .contains(&last),
                            "{last}"
                        );
                        let text = CStr::from_ptr(text).to_bytes();
                        assert_eq!(last == MAGCAL_STATUS_OK, text.is_empty());
                        assert!(schedules[slot] || count <= trainings as u64);
                    } else {
                        assert_eq!((last, count), (-1, u64::MAX));
                    }
                }
                11 => {
                    let len = input.u8() as usize % 40;
                    let mut counts = vec![7u32; len];
                    let p = if len == 0 {
                        null_mut()
                    } else {
                        counts.as_mut_ptr()
                    };
                    let st = magcal_coverage(cal, p, len);
                    assert_status(st);
                    if st != MAGCAL_STATUS_OK {
                        assert!(counts.iter().all(|&c| c == 7));
                    }
                }
                12 => {
                    // Every pointer NULL where one is needed.
                    let mut h = 0.0;
                    let st = magcal_correct(cal, 1.0, null_mut());
                    assert_status(st);
                    assert!(st == MAGCAL_STATUS_NULL_POINTER || st == MAGCAL_STATUS_NOT_TRAINED);
                    assert_eq!(
                        magcal_get_report(cal, null_mut()),
                        MAGCAL_STATUS_NULL_POINTER
                    );
                    assert_eq!(magcal_new(null(), null_mut()), MAGCAL_STATUS_NULL_POINTER);
                    assert_eq!(
                        magcal_load_from_buffer(null(), 3, &mut null_mut()),
                        MAGCAL_STATUS_NULL_POINTER
                    );
                    let st = magcal_compass_heading(
                        input.f64(),
                        input.f64(),
                        input.f64(),
                        input.f64(),
                        input.f64(),
                        &mut h,
                    );
                    assert_status(st);
                    if st == MAGCAL_STATUS_OK {
                        assert!((0.0..360.0).contains(&h), "{h}");
                    }
                }
                13 => {
                    // A turn of field readings without a reference, with a
                    // hard iron up to four times the field, or one raw one.
                    if input.u8() % 4 == 0 {
                        let v = [
                            input.f64(),
                            input.f64(),
                            input.f64(),
                            input.f64(),
                            input.f64(),
                        ];
                        if added[slot] < MAX_SAMPLES {
                            let st = magcal_add_field_sample(cal, v[0], v[1], v[2], v[3], v[4]);
                            assert_status(st);
                            if st == MAGCAL_STATUS_OK {
                                added[slot] += 1;
                            }
                        }
                    } else {
                        let n = (input.u8() as usize * 2).min(MAX_SAMPLES - added[slot]);
                        let hard = [
                            (input.u8() as f64 - 128.0) / 32.0,
                            (input.u8() as f64 - 128.0) / 32.0,
                        ];
                        let tilt = input.u8() as f64 / 4.0;
                        for i in 0..n {
                            let psi = (i as f64 * 360.0 / n as f64).to_radians();
                            let st = magcal_add_field_sample(
                                cal,
                                psi.cos() + hard[0],
                                -psi.sin() + hard[1],
                                1.5,
                                tilt * (7.0 * psi).sin(),
                                tilt * (5.0 * psi).cos(),
                            );
                            assert_status(st);
                            if st == MAGCAL_STATUS_OK {
                                added[slot] += 1;
                            }
                        }
                    }
                }
                14 => {
                    let mut h = -7.0;
                    let v = [
                        input.f64(),
                        input.f64(),
                        input.f64(),
                        input.f64(),
                        input.f64(),
                    ];
                    let st = magcal_correct_mag(cal, v[0], v[1], v[2], v[3], v[4], &mut h);
                    assert_status(st);
                    if st == MAGCAL_STATUS_OK {
                        assert!((0.0..360.0).contains(&h), "{h}");
                    } else {
                        assert_eq!(h, -7.0);
                    }
                    let (mut h2, mut a) = (-7.0, -7.0);
                    let st2 = magcal_correct_mag_with_accuracy(
                        cal, v[0], v[1], v[2], v[3], v[4], &mut h2, &mut a,
                    );
                    assert_eq!(st2, st);
                    if st2 == MAGCAL_STATUS_OK {
                        assert_eq!(h2, h);
                        assert!(a.is_finite() && (0.0..=180.0).contains(&a), "{a}");
                    } else {
                        assert_eq!((h2, a), (-7.0, -7.0));
                    }
                }
                _ if input.u8() % 2 == 0 => {
                    // A training on a thread of its own, beside the calls
                    // that follow (one per slot at a time).
                    if trainings < MAX_TRAININGS && trainers[slot].is_none() {
                        trainings += 1;
                        let cal = Shared(cal);
                        trainers[slot] = Some(std::thread::spawn(move || {
                            let cal = cal;
                            let mut report = empty_report();
                            let before = report;
                            // NULL or a live handle, freed only after this
                            // thread is joined (the unsafe block around
                            // the match covers this closure).
                            let st = magcal_train(cal.0, &mut report);
                            assert_status(st);
                            if st != MAGCAL_STATUS_OK {
                                assert_eq!(report, before);
                            }
                        }));
                    }
                }
                _ => {
                    let code = input.u32() as i32;
                    assert!(!magcal_status_string(code).is_null());
                    assert!(!magcal_version().is_null());
                    let _ = magcal_sample_count(cal);
                }
            }
        }
    }
    for (h, trainer) in handles.into_iter().zip(&mut trainers) {
        join(trainer);
        // SAFETY: NULL or a live handle of ours, freed once, its training
        // thread joined.
        unsafe { magcal_free(h) };
    }
}
