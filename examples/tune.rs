use magcal::angle::wrap_180;
use magcal::rng::Rng;
use magcal::sim::{paper_draw, test_set, SimConfig};
use magcal::{Calibrator, Config};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let wd: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(0.1);
    let restarts: u32 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(3);
    for frac in [0.0625, 0.125, 0.25] {
        let (mut s_noisy, mut s_clean, mut s_floor, mut s_mean, mut worst) =
            (0.0, 0.0, 0.0, 0.0, 0.0f64);
        let t0 = Instant::now();
        let mut its = 0;
        for draw in 0..10u64 {
            let sc = paper_draw(&SimConfig::paper(frac), 1000 + draw);
            let mut cal = Calibrator::new(Config {
                weight_decay: wd,
                restarts,
                ..Config::default()
            })
            .unwrap();
            for s in &sc.training {
                cal.add_sample(s.compass_deg, s.true_deg).unwrap();
            }
            let rep = cal.train().unwrap();
            its += rep.iterations;
            let mut rng = Rng::new(5000 + draw);
            let noisy = test_set(&sc.errors, 960, 0.035, &mut rng);
            let clean = test_set(&sc.errors, 960, 0.0, &mut rng);
            let rms = |set: &[magcal::sim::SimSample]| {
                let e: Vec<f64> = set
                    .iter()
                    .map(|s| wrap_180(cal.correct(s.compass_deg).unwrap() - s.true_deg))
                    .collect();
                (
                    (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt(),
                    e.iter().sum::<f64>() / e.len() as f64,
                )
            };
            let floor = (noisy
                .iter()
                .map(|s| {
                    wrap_180(sc.errors.true_heading_of(s.compass_deg).unwrap() - s.true_deg).powi(2)
                })
                .sum::<f64>()
                / 960.0)
                .sqrt();
            let (rn, mn) = rms(&noisy);
            let (rc, _) = rms(&clean);
            let truth_rej = sc.training.iter().filter(|s| s.disturbed).count();
            println!("  draw {draw}: noisy {rn:.3} clean {rc:.3} floor {floor:.3} rejected {} (true {truth_rej}) its {}", rep.samples_rejected, rep.iterations);
            s_noisy += rn;
            s_clean += rc;
            s_floor += floor;
            s_mean += mn;
            worst = worst.max(rc);
        }
        println!("{frac}: noisy {:.3} clean {:.3} floor {:.3} mean {:.3} worst clean {worst:.3}  time/train {:.1} ms its/train {}", s_noisy/10.0, s_clean/10.0, s_floor/10.0, s_mean/10.0, t0.elapsed().as_secs_f64()*100.0, its/10);
    }
}
