//! Corrections beside trainings (issue 22), measured through the C API as
//! a navigation loop calls it: one thread corrects a fixed magnetometer
//! reading (`magcal_correct_mag`) at 1 kHz, then flat out, while another
//! trains the same handle over and over (`magcal_train`) on a window that
//! moves on between trainings, of 24 000 samples (a 40 Hz sensor's ten
//! minutes) and of 1 200 (a new model every few tens of milliseconds,
//! where a torn read would show). It prints the correction latency's
//! median, 99.9th and 99.99th percentiles and worst, the trainings'
//! durations beside them, and checks that every answer is bit for bit one
//! that a model in use gave. Then it times `magcal_add_sample` with
//! background refits (`retrain_in_background`) at 1 kHz and flat out.
//!
//! `cargo run --release --example realtime [-- --quick] [--seconds S] [--only corrections|adds]`
//!
//! The 1 kHz loop wakes as a navigation loop does: it sleeps to an
//! absolute deadline (`clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`)
//! less [`SPIN`], then spins to the deadline itself. Only the call is
//! timed (two clock reads around it). Right after the timed call it makes
//! the same call again, timed apart ("warm"): the first call after a wake
//! meets caches and TLBs that whatever ran on the core meanwhile has
//! filled, the second the ones the first left. As a yardstick of what a
//! cold wake costs on the machine, whatever the code, the same loop also
//! times reading one byte from each of 16 pages of a buffer of its own
//! (`cold 16-page read`).
//!
//! `--seconds` sets each 1 kHz run's length (default 20: 20 000
//! corrections, so that the 99.99th percentile is not the worst); the flat
//! out runs take a fifth of it. `--quick` runs briefly, to check that it
//! runs (tests/examples.rs does). Exits with status 1 if any answer is no
//! model's. The figures print as markdown tables (docs/realtime.md pastes
//! them). The worst latency on a machine shared with other work is the
//! scheduler's (a thread preempted between its two clock reads).

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use magcal::ffi::*;
use magcal::sim::Rng;

/// Latencies in nanoseconds: exact counts below 100 us, the rest kept.
struct Latencies {
    counts: Vec<u64>,
    over: Vec<u64>,
    n: u64,
}

const EXACT_NS: usize = 100_000;

impl Latencies {
    fn new() -> Self {
        Latencies {
            counts: vec![0; EXACT_NS],
            over: Vec::new(),
            n: 0,
        }
    }

    #[inline]
    fn record(&mut self, d: Duration) {
        let ns = d.as_nanos() as u64;
        match self.counts.get_mut(ns as usize) {
            Some(c) => *c += 1,
            None => self.over.push(ns),
        }
        self.n += 1;
    }

    /// The `q`-quantile, nanoseconds (`q = 1` the worst).
    fn quantile(&mut self, q: f64) -> u64 {
        let rank = ((q * self.n as f64).ceil() as u64).clamp(1, self.n.max(1));
        let mut seen = 0;
        for (ns, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return ns as u64;
            }
        }
        self.over.sort_unstable();
        self.over[(rank - seen - 1) as usize]
    }

    /// `calls | median | 99.9 % | 99.99 % | worst`, as markdown cells.
    fn cells(&mut self) -> String {
        let (p50, p999, p9999, worst) = (
            self.quantile(0.5),
            self.quantile(0.999),
            self.quantile(0.9999),
            self.quantile(1.0),
        );
        format!(
            "{} | {} | {} | {} | {}",
            count(self.n),
            us(p50),
            us(p999),
            us(p9999),
            us(worst)
        )
    }

    /// The 99.9th percentile alone.
    fn p999(&mut self) -> String {
        us(self.quantile(0.999))
    }
}

/// Nanoseconds as microseconds (or milliseconds), to three figures.
fn us(ns: u64) -> String {
    let x = ns as f64 / 1e3;
    if x >= 1000.0 {
        format!("{:.1} ms", x / 1e3)
    } else if x >= 10.0 {
        format!("{x:.1} us")
    } else {
        format!("{x:.2} us")
    }
}

/// A call count, M for millions.
fn count(n: u64) -> String {
    if n >= 1_000_000 {
        format!("{:.1} M", n as f64 / 1e6)
    } else {
        n.to_string()
    }
}

/// How long the 1 kHz loop spins before its deadline, after sleeping.
const SPIN: Duration = Duration::from_micros(100);

/// The 1 kHz loop's clock: absolute deadlines a millisecond apart.
struct Ticker {
    next: Instant,
}

impl Ticker {
    fn new() -> Self {
        Ticker {
            next: Instant::now(),
        }
    }

    /// Sleeps to [`SPIN`] before the next deadline, then spins to it.
    fn wait(&mut self) {
        self.next += Duration::from_millis(1);
        sleep_until(self.next.checked_sub(SPIN).unwrap_or(self.next));
        while Instant::now() < self.next {
            std::hint::spin_loop();
        }
    }
}

/// Sleeps to `deadline` by the monotonic clock, an absolute time (no drift
/// from the time it takes to compute the sleep).
#[cfg(target_os = "linux")]
fn sleep_until(deadline: Instant) {
    // Instant is CLOCK_MONOTONIC on Linux: the deadline as that clock's
    // time, from the clock now and the time left.
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    let left = deadline.saturating_duration_since(Instant::now());
    // SAFETY: a writable timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut now) };
    let ns = now.tv_nsec as u64 + u64::from(left.subsec_nanos());
    let at = libc::timespec {
        tv_sec: now.tv_sec + left.as_secs() as libc::time_t + (ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (ns % 1_000_000_000) as _,
    };
    // SAFETY: a valid timespec; no remainder is asked for (absolute).
    while unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &at,
            std::ptr::null_mut(),
        )
    } == libc::EINTR
    {}
}

#[cfg(not(target_os = "linux"))]
fn sleep_until(deadline: Instant) {
    std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
}

/// One byte from each of 16 pages of `buf` ([`YARDSTICK_BYTES`] long),
/// on different cache sets.
#[inline(never)]
fn read_16_pages(buf: &[u8]) -> u8 {
    (0..16).fold(0u8, |acc, p| {
        // SAFETY: a reference to a byte of `buf` (the index is checked),
        // valid and aligned for a read; volatile so the read is made.
        acc.wrapping_add(unsafe { std::ptr::read_volatile(&buf[p * 5 * 4096 + 64 * p]) })
    })
}

/// The yardstick's buffer: 16 reads 5 pages apart, and a page to spare.
const YARDSTICK_BYTES: usize = 16 * 5 * 4096 + 4096;

/// Sample `i` of a compass whose deviation drifts slowly (every window
/// trains a model of its own), a turn every 1200 samples; the field that
/// gives it, level, for `magcal_add_mag_sample`.
fn drifting(i: usize, rng: &mut Rng) -> ([f64; 3], f64) {
    let truth = (i as f64 * 0.3) % 360.0;
    let t = truth.to_radians();
    let swing = 5.0 + 2.0 * (i as f64 / 5000.0).sin();
    let compass =
        (truth - 8.0 + swing * t.sin() + 1.5 * (2.0 * t).cos() + 0.1 * rng.normal()).to_radians();
    // Heading = atan2(-y, x) for a level sensor (x forward, y right).
    ([0.5 * compass.cos(), -0.5 * compass.sin(), 0.35], truth)
}

/// A compass reading of about 123 degrees, level.
const READING: [f64; 3] = [-0.2723, -0.4193, 0.35];

#[derive(Clone, Copy)]
struct Handle(*mut MagcalCalibrator);
// SAFETY: the C API's contract: every call but magcal_free may run on any
// thread beside any other on one handle; magcal_free runs after the joins.
unsafe impl Send for Handle {}
// SAFETY: as above.
unsafe impl Sync for Handle {}

fn check(status: MagcalStatus, what: &str) {
    if status != MAGCAL_STATUS_OK {
        // SAFETY: the message is a NUL-terminated string of this thread.
        let m = unsafe { std::ffi::CStr::from_ptr(magcal_last_error_message()) };
        panic!("{what}: status {status}: {}", m.to_string_lossy());
    }
}

fn new_handle(window: u32, retrain_every: u64, background: bool) -> Handle {
    let mut config = magcal_config_default();
    config.max_samples = window;
    config.retrain_every = retrain_every;
    config.retrain_in_background = u32::from(background);
    let mut cal = std::ptr::null_mut();
    // SAFETY: a valid config and out pointer.
    check(unsafe { magcal_new(&config, &mut cal) }, "magcal_new");
    Handle(cal)
}

fn add(cal: Handle, rng: &mut Rng, from: usize, n: usize) {
    for i in from..from + n {
        let ([mx, my, mz], r) = drifting(i, rng);
        // SAFETY: a live handle.
        check(
            unsafe { magcal_add_mag_sample(cal.0, mx, my, mz, 0.0, 0.0, r) },
            "add",
        );
    }
}

fn correct(cal: Handle) -> f64 {
    let [mx, my, mz] = READING;
    let mut h = 0.0;
    // SAFETY: a live handle, a writable double.
    check(
        unsafe { magcal_correct_mag(cal.0, mx, my, mz, 0.0, 0.0, &mut h) },
        "correct",
    );
    h
}

/// How the correcting thread paces its calls.
#[derive(Clone, Copy, PartialEq)]
enum Pace {
    Khz,
    FlatOut,
}

impl Pace {
    fn name(self) -> &'static str {
        match self {
            Pace::Khz => "1 kHz",
            Pace::FlatOut => "flat out",
        }
    }
}

/// One run: corrections at `pace` for `seconds` beside continuous
/// trainings on `window` samples (the window moved on by `step` before
/// each). Prints its table row; returns the answers that were no model's.
fn run(window: u32, step: usize, pace: Pace, seconds: f64) -> usize {
    let cal = new_handle(window, 0, false);
    let mut rng = Rng::new(22);
    add(cal, &mut rng, 0, window as usize);
    // SAFETY: a live handle.
    check(
        unsafe { magcal_train(cal.0, std::ptr::null_mut()) },
        "train",
    );
    let first = correct(cal).to_bits();

    let stop = Arc::new(AtomicBool::new(false));
    // Odd while the trainer is inside magcal_train: a correction that
    // reads the same odd value before and after it ran within a training.
    let phase = Arc::new(AtomicU64::new(0));
    let trainer = {
        let (stop, phase) = (Arc::clone(&stop), Arc::clone(&phase));
        std::thread::spawn(move || {
            let cal = cal;
            let mut answers = BTreeSet::from([first]);
            let mut times = Vec::new();
            let mut refused = 0;
            let mut next = window as usize;
            while step > 0 && !stop.load(Ordering::Relaxed) {
                add(cal, &mut rng, next, step);
                next += step;
                let t = Instant::now();
                phase.fetch_add(1, Ordering::SeqCst);
                // SAFETY: a live handle.
                let status = unsafe { magcal_train(cal.0, std::ptr::null_mut()) };
                phase.fetch_add(1, Ordering::SeqCst);
                times.push(t.elapsed().as_secs_f64());
                if status == MAGCAL_STATUS_INSUFFICIENT_DATA
                    || status == MAGCAL_STATUS_TRAINING_FAILED
                {
                    // Refused: the previous model stays in use.
                    refused += 1;
                    continue;
                }
                check(status, "train");
                // Only this thread trains: the model in use is this one.
                answers.insert(correct(cal).to_bits());
            }
            (answers, times, refused)
        })
    };
    let mut lat = Latencies::new();
    let mut warm = Latencies::new();
    let mut seen = BTreeSet::new();
    let mut within = 0u64;
    let [mx, my, mz] = READING;
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut ticker = Ticker::new();
    let mut h = 0.0;
    loop {
        if pace == Pace::Khz {
            ticker.wait();
        }
        let before = phase.load(Ordering::SeqCst);
        let t = Instant::now();
        // SAFETY: a live handle, a writable double.
        let status = unsafe { magcal_correct_mag(cal.0, mx, my, mz, 0.0, 0.0, &mut h) };
        let t1 = Instant::now();
        lat.record(t1 - t);
        if before % 2 == 1 && phase.load(Ordering::SeqCst) == before {
            within += 1;
        }
        check(status, "correct");
        seen.insert(h.to_bits());
        if pace == Pace::Khz {
            let t = Instant::now();
            // SAFETY: as above.
            let status = unsafe { magcal_correct_mag(cal.0, mx, my, mz, 0.0, 0.0, &mut h) };
            warm.record(t.elapsed());
            check(status, "correct");
            seen.insert(h.to_bits());
        }
        if t1 >= end {
            break;
        }
    }
    stop.store(true, Ordering::Relaxed);
    let (answers, mut times, refused) = trainer.join().unwrap();
    // SAFETY: the other thread has finished.
    unsafe { magcal_free(cal.0) };
    times.sort_by(f64::total_cmp);
    let strangers = seen.difference(&answers).count();
    let what = format!(
        "{}, {}",
        if step == 0 {
            "no training".to_string()
        } else {
            format!("{window} samples")
        },
        pace.name()
    );
    let beside = if step == 0 {
        "-".to_string()
    } else {
        format!(
            "{}{} ({:.0} ms; {} corrections within one)",
            times.len(),
            if refused > 0 {
                format!(", {refused} refused")
            } else {
                String::new()
            },
            times.get(times.len() / 2).copied().unwrap_or(0.0) * 1e3,
            within
        )
    };
    println!(
        "| {what} | {} | {} | {beside} | {strangers} ({} models) |",
        lat.cells(),
        if pace == Pace::Khz {
            warm.p999()
        } else {
            "-".into()
        },
        answers.len()
    );
    strangers
}

/// The yardstick: the 1 kHz loop's wake, then one byte read from each of
/// 16 pages, timed as a correction is.
fn yardstick(seconds: f64) {
    let buf = vec![1u8; YARDSTICK_BYTES];
    let mut lat = Latencies::new();
    let mut warm = Latencies::new();
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut ticker = Ticker::new();
    loop {
        ticker.wait();
        let t = Instant::now();
        std::hint::black_box(read_16_pages(&buf));
        let t1 = Instant::now();
        lat.record(t1 - t);
        let t = Instant::now();
        std::hint::black_box(read_16_pages(&buf));
        warm.record(t.elapsed());
        if t1 >= end {
            break;
        }
    }
    println!(
        "| cold 16-page read, 1 kHz (no library call) | {} | {} | - | - |",
        lat.cells(),
        warm.p999()
    );
}

/// `magcal_add_mag_sample` timed with background refits every
/// `retrain_every` samples on `window` (0: none, the baseline), at `pace`
/// for `seconds` (after a tenth of that untimed); at 1 kHz a second add
/// follows each, timed apart (warm). Prints its table row.
fn adds(window: u32, retrain_every: u64, pace: Pace, seconds: f64) {
    let cal = new_handle(window, retrain_every, retrain_every > 0);
    let mut rng = Rng::new(23);
    add(cal, &mut rng, 0, window as usize);
    let mut lat = Latencies::new();
    let mut warm = Latencies::new();
    // The same loop untimed first, for a tenth of the run: the figures
    // are the steady state's, not those of the first refits (whose change
    // lists grow from nothing, and malloc adapting its mmap threshold).
    let timed_from = Instant::now() + Duration::from_secs_f64(seconds / 10.0);
    let end = timed_from + Duration::from_secs_f64(seconds);
    let mut ticker = Ticker::new();
    let mut i = window as usize;
    loop {
        if pace == Pace::Khz {
            ticker.wait();
        }
        if Instant::now() < timed_from {
            add(cal, &mut rng, i, if pace == Pace::Khz { 2 } else { 1 });
            i += 2;
            continue;
        }
        let ([mx, my, mz], r) = drifting(i, &mut rng);
        i += 1;
        let t = Instant::now();
        // SAFETY: a live handle.
        let status = unsafe { magcal_add_mag_sample(cal.0, mx, my, mz, 0.0, 0.0, r) };
        let t1 = Instant::now();
        lat.record(t1 - t);
        check(status, "add");
        if pace == Pace::Khz {
            let ([mx, my, mz], r) = drifting(i, &mut rng);
            i += 1;
            let t = Instant::now();
            // SAFETY: a live handle.
            let status = unsafe { magcal_add_mag_sample(cal.0, mx, my, mz, 0.0, 0.0, r) };
            warm.record(t.elapsed());
            check(status, "add");
        }
        if t1 >= end {
            break;
        }
    }
    let (mut status, mut trainings) = (MAGCAL_STATUS_OK, 0u64);
    // SAFETY: a live handle, writable outputs.
    check(
        unsafe { magcal_last_training(cal.0, &mut status, std::ptr::null_mut(), &mut trainings) },
        "last_training",
    );
    let t = Instant::now();
    // SAFETY: no other thread of ours uses the handle.
    unsafe { magcal_free(cal.0) };
    let free = t.elapsed();
    println!(
        "| {window}, {}, {} | {} | {} | {} | {:.1} ms |",
        if retrain_every == 0 {
            "no refits".to_string()
        } else {
            format!("refit/{retrain_every}")
        },
        pace.name(),
        lat.cells(),
        if pace == Pace::Khz {
            warm.p999()
        } else {
            "-".into()
        },
        if retrain_every == 0 {
            "-".to_string()
        } else {
            // SAFETY: a static NUL-terminated string.
            let last = unsafe { std::ffi::CStr::from_ptr(magcal_status_string(status)) };
            format!("{trainings} (the last: {})", last.to_string_lossy())
        },
        free.as_secs_f64() * 1e3
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let seconds = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(if quick { 0.3 } else { 20.0 });
    let only = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
        .map(String::as_str);
    let mut strangers = 0;
    if only != Some("adds") {
        println!(
            "| corrections (`magcal_correct_mag`) | calls | median | 99.9 % | 99.99 % | worst \
             | warm 99.9 % | trainings beside (median) | answers no model's |"
        );
        println!("|---|---|---|---|---|---|---|---|---|");
        strangers += corrections(seconds);
        yardstick(seconds);
        println!("\n{strangers} answers no model's\n");
    }
    if only != Some("corrections") {
        println!(
            "| adds (`magcal_add_mag_sample`) | calls | median | 99.9 % | 99.99 % | worst \
             | warm 99.9 % | background refits | magcal_free |"
        );
        println!("|---|---|---|---|---|---|---|---|---|");
        for (window, every) in [(1200, 0), (24_000, 1200), (1200, 40)] {
            adds(window, every, Pace::Khz, seconds);
            adds(window, every, Pace::FlatOut, seconds / 5.0);
        }
    }
    if strangers > 0 {
        println!("{strangers} answers were no model's");
        std::process::exit(1);
    }
}

/// The correction runs; the answers that were no model's.
fn corrections(seconds: f64) -> usize {
    let mut strangers = 0;
    // The baseline: the same loops with no training beside them.
    strangers += run(1200, 0, Pace::Khz, seconds);
    strangers += run(1200, 0, Pace::FlatOut, seconds / 5.0);
    for (window, step) in [(24_000, 1200), (1200, 40)] {
        strangers += run(window, step, Pace::Khz, seconds);
        strangers += run(window, step, Pace::FlatOut, seconds / 5.0);
    }
    strangers
}
