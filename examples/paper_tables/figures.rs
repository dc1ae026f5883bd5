//! Figures like the paper's 2, 4 and 5, for the sensor of its Table 1 test 7
//! (the one its figures show): the distorted field locus, the compass-vs-true
//! heading relation with the training samples (rejected ones marked) and the
//! network's curve, and the heading error before and after calibration.

use std::path::Path;

use magcal::sim::{draw_with, SensorErrors, SimConfig};
use magcal::wrap_180;
use magcal::{Calibrator, Config};
use plotters::prelude::*;

type Failure = Box<dyn std::error::Error>;

const RED: RGBColor = RGBColor(200, 30, 30);
const BLUE: RGBColor = RGBColor(30, 80, 200);
const GREY: RGBColor = RGBColor(150, 150, 150);

/// Writes the figures into `dir` and returns their paths.
pub fn write_all(dir: &Path) -> Result<Vec<String>, Failure> {
    std::fs::create_dir_all(dir)?;
    let errors = SensorErrors {
        bias_x: 0.009,
        bias_y: 0.5,
        sf_x: 1.196,
        sf_y: 1.978,
        declination_deg: -9.594,
    };
    let cfg = SimConfig::paper(0.125);
    let s = draw_with(errors, &cfg, 7);
    let mut cal = Calibrator::new(Config::default())?;
    for x in &s.training {
        cal.add_sample(x.compass_deg, x.reference_deg)?;
    }
    cal.train()?;
    let rejected: Vec<bool> = cal.samples().map(|x| x.rejected).collect();

    let locus = dir.join("field_locus.svg");
    {
        let root = SVGBackend::new(&locus, (560, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Magnetic field locus (paper Fig. 4)", ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(44)
            .build_cartesian_2d(-2.6f64..2.6, -2.6f64..2.6)?;
        chart.configure_mesh().x_desc("MxH").y_desc("MyH").draw()?;
        let circle = (0..=360).map(|d| {
            let t = (d as f64).to_radians();
            (t.cos(), -t.sin())
        });
        chart
            .draw_series(LineSeries::new(circle, BLACK.stroke_width(2)))?
            .label("true field")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], BLACK));
        let clean = s.training.iter().filter(|x| !x.disturbed);
        chart
            .draw_series(clean.map(|x| Circle::new((x.field[0], x.field[1]), 2, BLUE.filled())))?
            .label("measured")
            .legend(|(x, y)| Circle::new((x + 8, y), 3, BLUE.filled()));
        let hit = s.training.iter().filter(|x| x.disturbed);
        chart
            .draw_series(hit.map(|x| Cross::new((x.field[0], x.field[1]), 3, RED)))?
            .label("measured, disturbed")
            .legend(|(x, y)| Cross::new((x + 8, y), 3, RED));
        chart
            .configure_series_labels()
            .background_style(WHITE)
            .border_style(BLACK)
            .draw()?;
        root.present()?;
    }

    let mapping = dir.join("heading_mapping.svg");
    {
        let root = SVGBackend::new(&mapping, (720, 540)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Compass heading vs true heading (paper Fig. 5)",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(44)
            .build_cartesian_2d(0f64..360.0, 0f64..360.0)?;
        chart
            .configure_mesh()
            .x_desc("compass heading (deg)")
            .y_desc("true heading (deg)")
            .draw()?;
        let kept = s.training.iter().zip(&rejected).filter(|(_, &r)| !r);
        chart
            .draw_series(
                kept.map(|(x, _)| Circle::new((x.compass_deg, x.reference_deg), 2, BLUE.filled())),
            )?
            .label("training samples")
            .legend(|(x, y)| Circle::new((x + 8, y), 3, BLUE.filled()));
        let out = s.training.iter().zip(&rejected).filter(|(_, &r)| r);
        chart
            .draw_series(out.map(|(x, _)| {
                Cross::new((x.compass_deg, x.reference_deg), 4, RED.stroke_width(2))
            }))?
            .label("rejected as disturbed")
            .legend(|(x, y)| Cross::new((x + 8, y), 4, RED));
        // The calibration curve, broken where it wraps past 360.
        let mut segment: Vec<(f64, f64)> = vec![];
        let mut segments = vec![];
        for k in 0..=1440 {
            let c = k as f64 * 0.25;
            let t = cal.correct(c.min(359.999))?;
            if let Some(&(_, last)) = segment.last() {
                if (t - last).abs() > 180.0 {
                    segments.push(std::mem::take(&mut segment));
                }
            }
            segment.push((c, t));
        }
        segments.push(segment);
        for (i, seg) in segments.into_iter().enumerate() {
            let series = chart.draw_series(LineSeries::new(seg, BLACK.stroke_width(2)))?;
            if i == 0 {
                series
                    .label("magcal network")
                    .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], BLACK));
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE)
            .border_style(BLACK)
            .draw()?;
        root.present()?;
    }

    let error = dir.join("heading_error.svg");
    {
        let root = SVGBackend::new(&error, (720, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        let before: Vec<(f64, f64)> = (0..720)
            .map(|k| {
                let t = k as f64 * 0.5;
                (
                    t,
                    wrap_180(errors.compass_of(errors.measure(t, [0.0, 0.0])) - t),
                )
            })
            .collect();
        let after: Vec<(f64, f64)> = before
            .iter()
            .map(|&(t, _)| {
                let c = errors.compass_of(errors.measure(t, [0.0, 0.0]));
                (t, wrap_180(cal.correct(c).unwrap_or(f64::NAN) - t))
            })
            .collect();
        let span = before.iter().map(|p| p.1.abs()).fold(1.0, f64::max) * 1.1;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Heading error before and after calibration (noise-free)",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(44)
            .build_cartesian_2d(0f64..360.0, -span..span)?;
        chart
            .configure_mesh()
            .x_desc("true heading (deg)")
            .y_desc("error (deg)")
            .draw()?;
        chart
            .draw_series(LineSeries::new(before, GREY.stroke_width(2)))?
            .label("compass")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], GREY));
        chart
            .draw_series(LineSeries::new(after, RED.stroke_width(2)))?
            .label("calibrated")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], RED));
        chart
            .configure_series_labels()
            .background_style(WHITE)
            .border_style(BLACK)
            .draw()?;
        root.present()?;
    }
    Ok([locus, mapping, error]
        .iter()
        .map(|p| p.display().to_string())
        .collect())
}
