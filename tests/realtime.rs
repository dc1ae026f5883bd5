//! Training beside a real-time loop (issue 22), through the C API as a C
//! program calls it and through `SharedCalibrator`: corrections while
//! another thread trains are each one model's answer, bit for bit; adds,
//! reports and saves go on meanwhile; trainings on one handle are
//! serialised; background refits train on the library's thread and
//! `magcal_free` joins it. No timing is asserted here: the latencies are
//! `examples/realtime.rs`'s to print.
//!
//! Also run under ThreadSanitizer and helgrind (docs/realtime.md says how).

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use magcal::ffi::*;
use magcal::sim::Rng;
use magcal::{Config, SharedCalibrator};

/// Sample `i` of a compass whose deviation drifts slowly (so that every
/// window trains a model of its own), a turn every 1200 samples, with a
/// tenth of a degree of noise: (compass, reference), degrees.
fn drifting(i: usize, rng: &mut Rng) -> (f64, f64) {
    let truth = (i as f64 * 0.3) % 360.0;
    let t = truth.to_radians();
    let swing = 5.0 + 2.0 * (i as f64 / 5000.0).sin();
    let compass = truth - 8.0 + swing * t.sin() + 1.5 * (2.0 * t).cos() + 0.1 * rng.normal();
    (compass, truth)
}

/// The fixed reading the correcting thread corrects: a level field whose
/// compass heading is about 123 degrees.
const READING: [f64; 3] = [-0.2723, 0.4193, 0.35];

/// A handle wrapper that may cross threads: the C API makes the handle
/// safe to share (every call but `magcal_free`).
#[derive(Clone, Copy)]
struct Handle(*mut MagcalCalibrator);
// SAFETY: the C API's contract: every call but magcal_free may run on any
// thread beside any other on one handle; magcal_free runs after the joins.
unsafe impl Send for Handle {}
// SAFETY: as above.
unsafe impl Sync for Handle {}

fn new_handle(config: &MagcalConfig) -> Handle {
    let mut cal = std::ptr::null_mut();
    // SAFETY: a valid config and out pointer.
    assert_eq!(unsafe { magcal_new(config, &mut cal) }, MAGCAL_STATUS_OK);
    Handle(cal)
}

/// `MAGCAL_REPORT_INIT`.
fn report_init() -> MagcalReport {
    // SAFETY: a plain C struct of integers and doubles: all zeros is valid.
    let mut r: MagcalReport = unsafe { std::mem::zeroed() };
    r.struct_size = std::mem::size_of::<MagcalReport>();
    r
}

fn add(cal: Handle, rng: &mut Rng, from: usize, n: usize) {
    for i in from..from + n {
        let (c, r) = drifting(i, rng);
        // SAFETY: a live handle.
        assert_eq!(unsafe { magcal_add_sample(cal.0, c, r) }, MAGCAL_STATUS_OK);
    }
}

/// What one model answers, as bits: for the fixed reading, the heading and
/// its accuracy (one call, so one model), and the correction of one
/// compass heading (another call).
fn answers(cal: Handle) -> Option<((u64, u64), u64)> {
    let (mut h, mut a, mut c) = (0.0, 0.0, 0.0);
    let [mx, my, mz] = READING;
    // SAFETY: a live handle, writable doubles.
    let st =
        unsafe { magcal_correct_mag_with_accuracy(cal.0, mx, my, mz, 0.0, 0.0, &mut h, &mut a) };
    if st == MAGCAL_STATUS_NOT_TRAINED {
        return None;
    }
    assert_eq!(st, MAGCAL_STATUS_OK);
    // SAFETY: as above.
    assert_eq!(
        unsafe { magcal_correct(cal.0, 200.0, &mut c) },
        MAGCAL_STATUS_OK
    );
    Some(((h.to_bits(), a.to_bits()), c.to_bits()))
}

/// One thread corrects flat out while another trains over and over on a
/// window that moves on between trainings: every answer (a heading with
/// its accuracy, read in one call, and a corrected compass heading) is
/// the answer of a model that was in use, bit for bit, the corrections
/// saw the models change, and none waited for a training: no correction
/// call spans a whole training, begun before it and ended after it (one
/// that waited for the fit would; an order of events, no time measured),
/// and nineteen in twenty or more began and ended while one ran.
fn corrections_beside_trainings(window: u32, step: usize, trainings: usize) {
    let mut config = magcal_config_default();
    config.max_samples = window;
    let cal = new_handle(&config);
    let mut rng = Rng::new(22);
    add(cal, &mut rng, 0, window as usize);
    // SAFETY: a live handle.
    assert_eq!(
        unsafe { magcal_train(cal.0, std::ptr::null_mut()) },
        MAGCAL_STATUS_OK
    );
    let (mut pairs, mut headings) = (BTreeSet::new(), BTreeSet::new());
    let (pair, heading) = answers(cal).unwrap();
    pairs.insert(pair);
    headings.insert(heading);

    let stop = Arc::new(AtomicBool::new(false));
    // Odd while this thread is inside magcal_train (the n-th training's
    // phase is 2n - 1).
    let phase = Arc::new(AtomicU64::new(0));
    let corrector = {
        let (stop, phase) = (Arc::clone(&stop), Arc::clone(&phase));
        std::thread::spawn(move || {
            // The whole handle (a closure would capture its pointer alone).
            let cal = cal;
            let (mut pairs, mut headings) = (BTreeSet::new(), BTreeSet::new());
            let mut calls = 0u64;
            // The corrections that began and ended within one training,
            // and those that began before one and ended after it.
            let (mut within, mut spanning) = (0u64, 0u64);
            while !stop.load(Ordering::Relaxed) {
                let before = phase.load(Ordering::SeqCst);
                let (mut h, mut a, mut c) = (0.0, 0.0, 0.0);
                let [mx, my, mz] = READING;
                // SAFETY: a live handle until the join below; writable doubles.
                let st = unsafe {
                    magcal_correct_mag_with_accuracy(cal.0, mx, my, mz, 0.0, 0.0, &mut h, &mut a)
                };
                assert_eq!(st, MAGCAL_STATUS_OK);
                // SAFETY: as above.
                assert_eq!(
                    unsafe { magcal_correct(cal.0, 200.0, &mut c) },
                    MAGCAL_STATUS_OK
                );
                let after = phase.load(Ordering::SeqCst);
                if before % 2 == 1 && after == before {
                    within += 1;
                }
                // A training's phase is odd: one began and ended between.
                if after >= before + 2 + before % 2 {
                    spanning += 1;
                }
                pairs.insert((h.to_bits(), a.to_bits()));
                headings.insert(c.to_bits());
                calls += 1;
            }
            (pairs, headings, calls, within, spanning)
        })
    };
    let mut next = window as usize;
    for _ in 0..trainings {
        add(cal, &mut rng, next, step);
        next += step;
        let mut report = report_init();
        phase.fetch_add(1, Ordering::SeqCst);
        // SAFETY: a live handle and report.
        let status = unsafe { magcal_train(cal.0, &mut report) };
        phase.fetch_add(1, Ordering::SeqCst);
        assert_eq!(status, MAGCAL_STATUS_OK);
        assert_eq!(report.samples_used, window);
        // Only this thread trains: the model in use now is this one.
        let (pair, heading) = answers(cal).unwrap();
        pairs.insert(pair);
        headings.insert(heading);
    }
    stop.store(true, Ordering::Relaxed);
    let (seen_pairs, seen_headings, calls, within, spanning) = corrector.join().unwrap();
    // SAFETY: every other thread has finished.
    unsafe { magcal_free(cal.0) };
    assert!(
        pairs.len() > trainings / 2,
        "{} models from {trainings} trainings",
        pairs.len()
    );
    let strangers =
        seen_pairs.difference(&pairs).count() + seen_headings.difference(&headings).count();
    assert!(
        strangers == 0,
        "{strangers} of {} distinct answers over {calls} calls are no model's",
        seen_pairs.len() + seen_headings.len()
    );
    assert!(
        seen_pairs.len() >= 2,
        "the corrections saw {} model(s)",
        seen_pairs.len()
    );
    eprintln!(
        "{window} samples: {calls} corrections, {within} within a training, {spanning} across one"
    );
    assert!(
        spanning == 0,
        "{spanning} of {calls} corrections began before a training and ended after it"
    );
    // And most ran within one: the trainer spends all but microseconds
    // of its loop in magcal_train (2 in 1000 corrections fell outside
    // here; with corrections waiting for the fit's lock, 16 in 100 did).
    // A share of calls, not of time: the scheduler pausing either thread
    // moves both counts alike.
    assert!(
        within * 20 >= calls * 19,
        "only {within} of {calls} corrections began and ended within a training"
    );
}

#[test]
fn corrections_beside_trainings_on_1200_samples() {
    corrections_beside_trainings(1200, 40, 24);
}

#[test]
fn corrections_beside_trainings_on_24000_samples() {
    corrections_beside_trainings(24_000, 400, 3);
}

/// While a training runs, the other calls go on: adds (to the window for
/// the next training), the report, the outcome, the coverage, saves to a
/// buffer. Once it ends, the report is its own, and the samples added
/// meanwhile are in the window for the next.
#[test]
fn other_calls_go_on_during_a_training() {
    let cal = Arc::new(SharedCalibrator::new(Config::default()).unwrap());
    let mut rng = Rng::new(5);
    for i in 0..1200 {
        let (c, r) = drifting(i, &mut rng);
        cal.add_sample(c, r).unwrap();
    }
    let first = cal.train().unwrap();
    let before = cal.to_bytes().unwrap();
    let barrier = Arc::new(Barrier::new(2));
    let trainer = {
        let (cal, barrier) = (Arc::clone(&cal), Arc::clone(&barrier));
        std::thread::spawn(move || {
            barrier.wait();
            cal.train().unwrap()
        })
    };
    barrier.wait();
    let mut added = 0;
    let mut reads = 0;
    while !trainer.is_finished() || added < 10 {
        let (c, r) = drifting(1200 + added, &mut rng);
        cal.add_sample(c, r).unwrap();
        added += 1;
        // Read before the outcome: if that is still the first training's,
        // so were these (a model, once replaced, never comes back).
        let report = cal.report().unwrap();
        let bytes = cal.to_bytes().unwrap();
        let (trainings, error) = cal.last_training();
        assert!(error.is_none());
        assert!(trainings == 1 || trainings == 2);
        assert!(report.samples_used >= 1200);
        if trainings == 1 {
            assert_eq!(report, first);
            assert!(bytes == before);
        }
        assert_eq!(cal.coverage().iter().sum::<u32>() as usize, 1200 + added);
        reads += 1;
    }
    assert!(reads >= 10);
    let second = trainer.join().unwrap();
    assert_eq!(cal.trainings(), 2);
    assert_eq!(cal.report().unwrap(), second);
    // The training saw the window as it began: the 1200 samples and
    // whichever were added before the copy; the rest wait for the next.
    assert!(second.samples_used >= 1200 && (second.samples_used as usize) < 1200 + added);
    assert_eq!(cal.sample_count(), 1200 + added);
    assert_eq!(cal.rejected().len(), 1200 + added);
    assert_eq!(cal.train().unwrap().samples_used as usize, 1200 + added);
}

/// Two trainings at once on one calibrator are serialised: both run, to
/// the end, and both are counted; the second trains the same window, so
/// it gives the first's model (same samples, same seed).
#[test]
fn trainings_at_once_are_serialised() {
    let cal = Arc::new(SharedCalibrator::new(Config::default()).unwrap());
    let mut rng = Rng::new(6);
    for i in 0..1200 {
        let (c, r) = drifting(i, &mut rng);
        cal.add_sample(c, r).unwrap();
    }
    let barrier = Arc::new(Barrier::new(2));
    let both: Vec<_> = (0..2)
        .map(|_| {
            let (cal, barrier) = (Arc::clone(&cal), Arc::clone(&barrier));
            std::thread::spawn(move || {
                barrier.wait();
                cal.train().unwrap()
            })
        })
        .collect();
    let reports: Vec<_> = both.into_iter().map(|t| t.join().unwrap()).collect();
    assert_eq!(reports[0], reports[1]);
    assert_eq!(cal.trainings(), 2);
}

/// Waits until `cal` has finished `n` trainings (a minute at most).
fn wait_for_trainings(cal: &SharedCalibrator, n: u64) -> u64 {
    let deadline = Instant::now() + Duration::from_secs(120);
    while cal.trainings() < n && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(2));
    }
    cal.trainings()
}

/// Background refits: the 300th add since the last refit began wakes the
/// calibrator's thread, which trains on the window; each outcome, a
/// refusal too, is published with its model; dropping the calibrator
/// joins the thread, also while it trains. (Samples are added in chunks
/// that each wait for their refit: a refit trains on every sample added
/// before it began, and the count restarts there.)
#[test]
fn background_refits_train_on_their_own_thread() {
    let config = Config {
        retrain_every: 300,
        retrain_in_background: true,
        max_samples: 1200,
        ..Config::default()
    };
    let cal = SharedCalibrator::new(config.clone()).unwrap();
    let mut rng = Rng::new(7);
    // A third of a turn: the refit the 300th add asks for refuses (a gap).
    for i in 0..300 {
        let (c, r) = drifting(i, &mut rng);
        cal.add_sample(c, r).unwrap();
    }
    assert_eq!(wait_for_trainings(&cal, 1), 1);
    assert!(matches!(
        cal.last_training_error(),
        Some(magcal::Error::InsufficientData(_))
    ));
    assert!(!cal.is_trained());
    // The rest of the turn: trained without a call to train.
    for chunk in 1..4 {
        for i in 300 * chunk..300 * (chunk + 1) {
            let (c, r) = drifting(i, &mut rng);
            cal.add_sample(c, r).unwrap();
        }
        assert_eq!(wait_for_trainings(&cal, chunk as u64 + 1), chunk as u64 + 1);
    }
    let report = cal
        .report()
        .expect("a background refit trained the calibrator");
    assert_eq!(report.samples_used, 1200);
    assert!(cal.last_training_error().is_none());
    let mut twin = magcal::Calibrator::new(Config {
        retrain_every: 0,
        retrain_in_background: false,
        ..config.clone()
    })
    .unwrap();
    let mut rng = Rng::new(7);
    for i in 0..1200 {
        let (c, r) = drifting(i, &mut rng);
        twin.add_sample(c, r).unwrap();
    }
    // Same window, same seed: the background refit's model.
    assert_eq!(&twin.train().unwrap(), &report);
    assert_eq!(
        cal.correct(100.0).unwrap().to_bits(),
        twin.correct(100.0).unwrap().to_bits()
    );
    // Dropped while a refit may be running: the thread is joined.
    for i in 1200..1500 {
        let (c, r) = drifting(i, &mut rng);
        cal.add_sample(c, r).unwrap();
    }
    drop(cal);
}

/// The C API's background refits: the adds return, `magcal_last_training`
/// tells the outcome with the trainings count, and `magcal_free` joins.
#[test]
fn c_background_refits_and_free() {
    let mut config = magcal_config_default();
    config.retrain_every = 600;
    config.retrain_in_background = 1;
    let cal = new_handle(&config);
    let mut rng = Rng::new(8);
    let (mut status, mut trainings) = (-1, 0u64);
    let mut message = std::ptr::null();
    for chunk in 0..2 {
        add(cal, &mut rng, 600 * chunk, 600);
        let deadline = Instant::now() + Duration::from_secs(120);
        while trainings <= chunk as u64 && Instant::now() < deadline {
            // SAFETY: a live handle, writable outputs.
            assert_eq!(
                unsafe { magcal_last_training(cal.0, &mut status, &mut message, &mut trainings) },
                MAGCAL_STATUS_OK
            );
            std::thread::sleep(Duration::from_millis(2));
        }
        assert_eq!(trainings, chunk as u64 + 1);
    }
    assert_eq!(status, MAGCAL_STATUS_OK);
    // SAFETY: the message is this thread's until its next magcal_last_training.
    assert_eq!(unsafe { std::ffi::CStr::from_ptr(message) }.to_bytes(), b"");
    assert!(answers(cal).is_some());
    add(cal, &mut rng, 1200, 600);
    // SAFETY: no other thread of ours uses the handle; the library's is joined.
    unsafe { magcal_free(cal.0) };
}

/// A shared calibrator trains its own copy of the window, kept up to date
/// from the window's changes (or copied whole when they outnumber its
/// samples): through drops, clearings and refusals it trains what a plain
/// calibrator fed the same calls trains, report, model and marks alike.
#[test]
fn a_shared_calibrator_trains_as_a_plain_one() {
    let config = Config {
        max_samples: 1300,
        ..Config::default()
    };
    let shared = SharedCalibrator::new(config.clone()).unwrap();
    let mut plain = magcal::Calibrator::new(config).unwrap();
    let mut rng = Rng::new(9);
    let mut next = 0;
    let mut feed = |n: usize, shared: &SharedCalibrator, plain: &mut magcal::Calibrator| {
        for _ in 0..n {
            let (c, r) = drifting(next, &mut rng);
            next += 1;
            shared.add_sample(c, r).unwrap();
            plain.add_sample(c, r).unwrap();
        }
    };
    // Each step: samples added (a clearing first where asked), then a
    // training. 1400 and 1350 changes outnumber the window (copied
    // whole); 300 drop as many; 100 after a clearing refuse.
    let mut trained = 0;
    for (clear, n) in [
        (false, 1400),
        (false, 300),
        (false, 40),
        (true, 100),
        (false, 1350),
        (false, 60),
    ] {
        if clear {
            shared.clear_samples();
            plain.clear_samples();
        }
        feed(n, &shared, &mut plain);
        let (a, b) = (shared.train(), plain.train());
        match (&a, &b) {
            (Ok(a), Ok(b)) => {
                assert_eq!(a, b);
                trained += 1;
            }
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
            _ => panic!("{a:?} against {b:?}"),
        }
        assert_eq!(shared.report(), plain.report().cloned());
        let marks: Vec<bool> = plain.samples().map(|s| s.rejected).collect();
        assert_eq!(shared.rejected(), marks);
        if let Ok(h) = plain.correct(77.0) {
            assert_eq!(shared.correct(77.0).unwrap().to_bits(), h.to_bits());
        }
    }
    assert_eq!(trained, 5);
    assert!(plain.report().unwrap().samples_dropped > 0);
}
