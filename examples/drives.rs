//! Simulated real drives (a phone in a car mount, GNSS course as the
//! reference; `magcal::sim::drive_draw`), replayed as a user runs them:
//! trained once on the first half and scored on the second, and online
//! (every minute, the last ten minutes' readings train, the next minute is
//! corrected with the model in use). Beside magcal, a plain least-squares
//! fit that knows which readings are disturbed.
//!
//! `cargo run --release --example drives [SEEDS]` prints the tables
//! (SEEDS drives a route, default 4). For comparisons, `DRIVES_MODEL=field`
//! or `hard_soft_iron` trains that model kind instead of the default, and
//! `DRIVES_PLAIN=1` plain least squares (no robust loss, no gates after the
//! fit); `DRIVES_REASONS=1` lists the online refusals; `DRIVES_FEED=accuracy`
//! adds each referenced reading with the receiver's stated course accuracy,
//! `DRIVES_FEED=all` every reading with it, no speed gate;
//! `DRIVES_PLOT=DIR` writes each route's first online replay's errors and
//! accuracies over the drive to `DIR/drives-online-ROUTE.svg`.

#[path = "../tests/common/drives.rs"]
mod drives;

use drives::{
    half_split_fed, half_split_truth, half_split_unreferenced, online_fed, Feed, WINDOW_S,
};
use magcal::sim::{drive_draw, largest_gap_deg, DriveConfig, Route};
use magcal::Config;

fn main() {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(4);
    println!("## Half split: trained on the first half, scored on the second\n");
    println!("| route | seed | first half covers | magcal | corrected | median | p90 | within acc | within 2 acc | truth median | truth p90 |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for route in Route::all() {
        for seed in 1..=seeds {
            let cfg = DriveConfig {
                change_at: 2.0,
                ..DriveConfig::new(route)
            };
            let drive = drive_draw(&cfg, seed);
            let n = drive.samples.len();
            let covers = 360.0
                - largest_gap_deg(
                    drive.samples[..n / 2]
                        .iter()
                        .filter(|s| drives::referenced(s))
                        .map(|s| s.course_deg),
                );
            let (report, scored) = half_split_fed(&drive, &half_config(), feed());
            let truth = half_split_truth(&drive);
            let outcome = match &report {
                Ok(r) => format!(
                    "{:?}, cv {:.2}, noise {:.2}, {} of {} rejected{}",
                    r.model,
                    r.cv_rms_deg,
                    r.noise_deg,
                    r.samples_rejected,
                    r.samples_used,
                    r.signature_change
                        .map_or(String::new(), |c| format!(", change at {c}"))
                ),
                Err(e) => format!("refused: {}", short(&e.to_string())),
            };
            println!(
                "| {} | {seed} | {covers:.0} | {outcome} | {:.0} % | {:.2} | {:.2} | {:.0} % | {:.0} % | {:.2} | {:.2} |",
                route.name(),
                100.0 * scored.corrected(),
                scored.median(),
                scored.quantile(0.9),
                100.0 * scored.within(1.0),
                100.0 * scored.within(2.0),
                truth.median(),
                truth.quantile(0.9),
            );
        }
    }
    println!("\n## Half split without a reference: the first half's readings alone, the offset from its course\n");
    println!("| route | seed | magcal | median | p90 | within acc | within 2 acc |");
    println!("|---|---|---|---|---|---|---|");
    for route in Route::all() {
        for seed in 1..=seeds {
            let drive = drive_draw(
                &DriveConfig {
                    change_at: 2.0,
                    ..DriveConfig::new(route)
                },
                seed,
            );
            let (report, scored) = half_split_unreferenced(&drive, &half_config());
            let outcome = match &report {
                Ok(r) => format!(
                    "cv {:.2}, {} of {} rejected",
                    r.cv_rms_deg, r.samples_rejected, r.samples_used
                ),
                Err(e) => format!("refused: {}", short(&e.to_string())),
            };
            println!(
                "| {} | {seed} | {outcome} | {:.2} | {:.2} | {:.0} % | {:.0} % |",
                route.name(),
                scored.median(),
                scored.quantile(0.9),
                100.0 * scored.within(1.0),
                100.0 * scored.within(2.0),
            );
        }
    }
    println!(
        "\n## Online: every minute the last ten minutes train; the next minute is corrected\n"
    );
    println!("| route | seed | refits refused | corrected | corrected after 180 deg | median | p90 | within acc | within 2 acc | truth median | truth p90 |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let config = Config {
        max_samples: WINDOW_S as u32,
        ..half_config()
    };
    for route in Route::all() {
        for seed in 1..=seeds {
            let drive = drive_draw(&DriveConfig::new(route), seed);
            let o = online_fed(&drive, &config, feed());
            let after = o
                .trace
                .iter()
                .filter(|(t, _, _)| *t as usize > o.turned_half_at)
                .count();
            let after_total = drive.samples.len().saturating_sub(o.turned_half_at + 1);
            println!(
                "| {} | {seed} | {} of {} | {:.0} % | {:.0} % | {:.2} | {:.2} | {:.0} % | {:.0} % | {:.2} | {:.2} |",
                route.name(),
                o.refused,
                o.refits,
                100.0 * o.scored.corrected(),
                100.0 * after as f64 / after_total.max(1) as f64,
                o.scored.median(),
                o.scored.quantile(0.9),
                100.0 * o.scored.within(1.0),
                100.0 * o.scored.within(2.0),
                o.truth.median(),
                o.truth.quantile(0.9),
            );
            if let (Some(dir), 1) = (std::env::var_os("DRIVES_PLOT"), seed) {
                let name = route.name().replace(' ', "-");
                let change = (drive.change_index < drive.samples.len())
                    .then(|| drive.samples[drive.change_index].time_s);
                plot(
                    &std::path::Path::new(&dir).join(format!("drives-online-{name}.svg")),
                    &format!("{}, seed 1, online: error and accuracy", route.name()),
                    &o.trace,
                    change,
                );
            }
            if std::env::var_os("DRIVES_REASONS").is_some() {
                for r in &o.reasons {
                    eprintln!("  {}: {}", route.name(), short(r));
                }
            }
        }
    }
}

/// The half split's configuration: the default, or the model kind
/// `DRIVES_MODEL` names (`field`, `hard_soft_iron`), for comparisons.
fn half_config() -> Config {
    let model = match std::env::var("DRIVES_MODEL").as_deref() {
        Ok("field") => magcal::ModelKind::Field,
        Ok("hard_soft_iron") => magcal::ModelKind::HardSoftIron,
        _ => magcal::ModelKind::Auto,
    };
    let default = Config::default();
    Config {
        model,
        robust: std::env::var_os("DRIVES_PLAIN").is_none(),
        keep_per_sector: std::env::var("DRIVES_KEEP")
            .ok()
            .and_then(|k| k.parse().ok())
            .unwrap_or(default.keep_per_sector),
        ..default
    }
}

/// How the readings are fed: `DRIVES_FEED=accuracy` adds the receiver's
/// stated course accuracy to the readings at 2 m/s or faster, `all` every
/// reading with it and no speed gate; by default the gated readings alone.
fn feed() -> Feed {
    match std::env::var("DRIVES_FEED").as_deref() {
        Ok("accuracy") => Feed::GatedWithAccuracy,
        Ok("all") => Feed::AllWithAccuracy,
        _ => Feed::Gated,
    }
}

/// The first clause of a refusal.
fn short(message: &str) -> String {
    let m: String = message.chars().take(90).collect();
    m.replace('|', "/")
}

/// Writes the online replay's errors and accuracies over the drive as an
/// SVG: each corrected reading's absolute error (grey dots), its accuracy
/// and twice it (blue), and the signature change (red).
fn plot(path: &std::path::Path, title: &str, trace: &[(f64, f64, f64)], change_s: Option<f64>) {
    use std::fmt::Write as _;
    const W: f64 = 720.0;
    const H: f64 = 300.0;
    const LEFT: f64 = 50.0;
    const BOTTOM: f64 = 40.0;
    const TOP_DEG: f64 = 20.0;
    let end = trace.last().map_or(1.0, |t| t.0).max(1.0);
    let x = |t: f64| LEFT + (W - LEFT - 10.0) * t / end;
    let y = |deg: f64| H - BOTTOM - (H - BOTTOM - 30.0) * deg.clamp(0.0, TOP_DEG) / TOP_DEG;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="11">"##
    );
    let _ = writeln!(s, r##"<rect width="{W}" height="{H}" fill="#ffffff"/>"##);
    let _ = writeln!(
        s,
        r##"<text x="{}" y="16" text-anchor="middle" font-size="13">{title}</text>"##,
        W / 2.0
    );
    for deg in [0.0, 5.0, 10.0, 15.0, 20.0] {
        let _ = writeln!(
            s,
            r##"<line x1="{LEFT}" x2="{}" y1="{:.1}" y2="{:.1}" stroke="#dddddd"/><text x="{}" y="{:.1}" text-anchor="end">{deg}</text>"##,
            W - 10.0,
            y(deg),
            y(deg),
            LEFT - 4.0,
            y(deg) + 4.0
        );
    }
    let minutes = (end / 60.0) as usize;
    for m in (0..=minutes).step_by(10) {
        let t = 60.0 * m as f64;
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{}" text-anchor="middle">{m}</text>"##,
            x(t),
            H - BOTTOM + 14.0
        );
    }
    let _ = writeln!(
        s,
        r##"<text x="{}" y="{}" text-anchor="middle">minutes (degrees up; errors above 20 drawn at 20)</text>"##,
        W / 2.0,
        H - 8.0
    );
    if let Some(c) = change_s {
        let _ = writeln!(
            s,
            r##"<line x1="{0:.1}" x2="{0:.1}" y1="30" y2="{1}" stroke="#cc0000" stroke-dasharray="4 3"/><text x="{2:.1}" y="40" fill="#cc0000">signature change</text>"##,
            x(c),
            H - BOTTOM,
            x(c) + 4.0
        );
    }
    // One dot per pixel the errors reach (a drive has thousands of them).
    let mut dots = std::collections::BTreeSet::new();
    for &(t, e, _) in trace {
        dots.insert((x(t).round() as i64, y(e.abs()).round() as i64));
    }
    // As one path of zero-length round-capped strokes: ten bytes a dot.
    let mut d = String::new();
    for (cx, cy) in dots {
        let _ = write!(d, "M{cx} {cy}h0");
    }
    let _ = writeln!(
        s,
        r##"<path d="{d}" stroke="#888888" stroke-width="2" stroke-linecap="round"/>"##
    );
    for (k, dash) in [(1.0, ""), (2.0, r##" stroke-dasharray="5 3""##)] {
        // The accuracy's largest value in each pixel column; a break in
        // the corrected readings breaks the line.
        let mut columns: Vec<(i64, f64, bool)> = vec![];
        let mut last = f64::NEG_INFINITY;
        for &(t, _, a) in trace {
            let (cx, broke) = (x(t).round() as i64, t - last > 5.0);
            last = t;
            match columns.last_mut() {
                Some(c) if c.0 == cx && !broke => c.1 = c.1.max(a),
                _ => columns.push((cx, a, broke)),
            }
        }
        let line = |points: &str| {
            format!(
                r##"<polyline fill="none" stroke="#1f5fbf" stroke-width="1.2"{dash} points="{points}"/>"##
            )
        };
        let mut points = String::new();
        for &(cx, a, broke) in &columns {
            if broke && !points.is_empty() {
                let _ = writeln!(s, "{}", line(&points));
                points.clear();
            }
            let _ = write!(points, "{cx},{:.0} ", y(k * a));
        }
        let _ = writeln!(s, "{}", line(&points));
    }
    let _ = writeln!(
        s,
        r##"<text x="{}" y="40" text-anchor="end"><tspan fill="#888888">&#9679; |error|</tspan>  <tspan fill="#1f5fbf">&#8212; accuracy  - - twice it</tspan></text>"##,
        W - 12.0
    );
    let _ = writeln!(s, "</svg>");
    std::fs::write(path, s).expect("the plot written");
}
