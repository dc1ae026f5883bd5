//! Speed figures for the README: training on 960, 10k and 100k samples,
//! `correct` one heading at a time and `correct_batch`.
//!
//! `cargo run --release --example benchmark`
//!
//! Each figure is the median of several runs after a warm-up; training cost
//! per sample is printed so linear growth can be checked.

use std::hint::black_box;
use std::time::Instant;

use magcal::sim::{paper_draw, SimConfig};
use magcal::{Calibrator, Config};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn trained_on(samples: usize) -> (Calibrator, f64) {
    let cfg = SimConfig {
        samples,
        ..SimConfig::paper(0.125)
    };
    let s = paper_draw(&cfg, 1001);
    let config = Config {
        max_samples: samples as u32,
        ..Config::default()
    };
    let mut cal = Calibrator::new(config).unwrap();
    for x in &s.training {
        cal.add_sample(x.compass_deg, x.true_deg).unwrap();
    }
    let runs = if samples <= 1000 {
        21
    } else if samples <= 10_000 {
        5
    } else {
        3
    };
    let times: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            black_box(cal.train().unwrap());
            t.elapsed().as_secs_f64()
        })
        .collect();
    (cal, median(times))
}

fn main() {
    println!(
        "magcal {} benchmark (release build, one thread)\n",
        magcal::VERSION
    );
    let mut cal960 = None;
    for n in [960usize, 10_000, 100_000] {
        let (cal, t) = trained_on(n);
        println!(
            "train, {n:>6} samples: {:>9.2} ms  ({:.2} us per sample, {} iterations)",
            t * 1e3,
            t * 1e6 / n as f64,
            cal.report().unwrap().iterations
        );
        if n == 960 {
            cal960 = Some(cal);
        }
    }
    let cal = cal960.unwrap();

    let inputs: Vec<f64> = (0..100_000).map(|i| (i as f64 * 0.0137) % 360.0).collect();
    let mut out = vec![0.0; inputs.len()];
    let per_call: Vec<f64> = (0..15)
        .map(|_| {
            let t = Instant::now();
            let mut acc = 0.0;
            for &c in &inputs {
                acc += cal.correct(black_box(c)).unwrap();
            }
            black_box(acc);
            t.elapsed().as_secs_f64() / inputs.len() as f64
        })
        .collect();
    println!(
        "\ncorrect, one heading a call: {:>6.1} ns per heading",
        median(per_call) * 1e9
    );
    let batch: Vec<f64> = (0..15)
        .map(|_| {
            let t = Instant::now();
            cal.correct_batch(black_box(&inputs), &mut out).unwrap();
            black_box(&out);
            t.elapsed().as_secs_f64() / inputs.len() as f64
        })
        .collect();
    println!(
        "correct_batch, 100k headings: {:>5.1} ns per heading",
        median(batch) * 1e9
    );

    // The field model on a simulated car (hard iron 3x the field, 3 deg of
    // tilt): training 960 readings, and correct_mag one reading a call.
    let car = magcal::sim::vehicle_draw(&magcal::sim::VehicleConfig::car(3.0, 0.125), 7);
    let mut field = Calibrator::new(Config {
        model: magcal::ModelKind::Field,
        ..Config::default()
    })
    .unwrap();
    for x in &car.training {
        field
            .add_mag_sample(x.mag, x.roll_deg, x.pitch_deg, x.reference_deg)
            .unwrap();
    }
    let times: Vec<f64> = (0..11)
        .map(|_| {
            let t = Instant::now();
            black_box(field.train().unwrap());
            t.elapsed().as_secs_f64()
        })
        .collect();
    println!(
        "\nfield model, train 960 car readings: {:>7.2} ms",
        median(times) * 1e3
    );
    let per_reading: Vec<f64> = (0..15)
        .map(|_| {
            let t = Instant::now();
            let mut acc = 0.0;
            for _ in 0..20 {
                for x in &car.test {
                    acc += field
                        .correct_mag(black_box(x.mag), x.roll_deg, x.pitch_deg)
                        .unwrap();
                }
            }
            black_box(acc);
            t.elapsed().as_secs_f64() / (20 * car.test.len()) as f64
        })
        .collect();
    println!(
        "field model, correct_mag, one reading a call: {:>5.1} ns per reading",
        median(per_reading) * 1e9
    );

    let sample = std::mem::size_of::<magcal::Sample>();
    let config = magcal::Config::default();
    println!(
        "\nmemory: {sample} bytes per sample in the window ({} KiB for the default {} samples), \
         model file {} bytes",
        sample * config.max_samples as usize / 1024,
        config.max_samples,
        cal.to_bytes().map(|b| b.len()).unwrap_or(0)
    );
}
