//! The two figures: `trajectories.png` (drawn like the paper's Fig. 2 and 3) and `trace.png`.
//!
//! Text is drawn with DejaVu Sans, compiled in (`assets/`, its licence beside it), so the plots
//! need no system fonts.

use std::path::Path;
use std::sync::Once;

use nalgebra::{Cholesky, Matrix2, Vector2};
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::run::RunLog;
use crate::scenario::Scenario;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            // The font is compiled in and known to parse; a failure only loses the text.
            let _ = plotters::style::register_font("sans-serif", style, FONT);
        }
    });
}

type Error = Box<dyn std::error::Error>;

/// Sensing zones: pink, as in Fig. 2.
const SENSING: RGBColor = RGBColor(214, 51, 132);
/// Communication zones: blue, as in Fig. 3.
const COMM: RGBColor = RGBColor(31, 96, 196);

/// Robot `i` of `n`: light to dark green.
fn robot_colour(i: usize, n: usize) -> RGBColor {
    let f = if n <= 1 {
        0.5
    } else {
        i as f64 / (n - 1) as f64
    };
    let lerp = |a: f64, b: f64| (a + (b - a) * f) as u8;
    RGBColor(lerp(120.0, 0.0), lerp(210.0, 90.0), lerp(110.0, 30.0))
}

/// Points on the k-σ ellipse of N(μ, Σ): μ + k·L·(cos θ, sin θ), L Lᵀ = Σ.
fn ellipse(mean: [f64; 2], cov: &[[f64; 2]; 2], k: f64) -> Vec<(f64, f64)> {
    let m = Matrix2::new(cov[0][0], cov[0][1], cov[1][0], cov[1][1]);
    let l = Cholesky::new(m)
        .map(|c| c.l())
        .unwrap_or_else(Matrix2::zeros);
    (0..=96)
        .map(|s| {
            let a = s as f64 / 96.0 * std::f64::consts::TAU;
            let p = Vector2::from(mean) + l * Vector2::new(a.cos(), a.sin()) * k;
            (p.x, p.y)
        })
        .collect()
}

fn circle(c: Vector2<f64>, r: f64) -> Vec<(f64, f64)> {
    (0..=96)
        .map(|s| {
            let a = s as f64 / 96.0 * std::f64::consts::TAU;
            (c.x + r * a.cos(), c.y + r * a.sin())
        })
        .collect()
}

/// `trajectories.png`: zone means with 1σ/2σ ellipses and true discs, robot paths in shades of
/// green (start ○, end ●), target paths in black.
pub fn trajectories(path: &Path, log: &RunLog, s: &Scenario) -> Result<(), Error> {
    register_font();
    let n_robots = s.robots.len();
    // The jamming disc's radius δ2·c* changes with the neighbours: draw the run's mean.
    let mean_c_star: f64 = {
        let all: Vec<f64> = log
            .ticks
            .iter()
            .flat_map(|t| t.robots.iter().map(|r| r.c_star))
            .collect();
        if all.is_empty() {
            0.0
        } else {
            all.iter().sum::<f64>() / all.len() as f64
        }
    };
    // Everything that must be in view.
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for t in &log.ticks {
        pts.extend(t.robots.iter().map(|r| (r.position.x, r.position.y)));
        pts.extend(t.targets.iter().map(|g| (g.truth.x, g.truth.y)));
    }
    for (z, truth) in s.sensing_zones.iter().zip(&log.world.sensing_zones) {
        pts.extend(ellipse(z.mean, &z.cov, 2.0));
        pts.extend(circle(truth.centre, truth.radius));
    }
    for (z, truth) in s.comm_zones.iter().zip(&log.world.comm_zones) {
        pts.extend(ellipse(z.mean, &z.cov, 2.0));
        pts.extend(circle(truth.centre, truth.delta * mean_c_star));
    }
    let (mut x0, mut x1, mut y0, mut y1) = pts.iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), &(x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)),
    );
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    // Equal aspect on a square plot area, 8 % margin.
    let span = (x1 - x0).max(y1 - y0).max(1.0) * 1.08;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (x0, x1, y0, y1) = (
        cx - span / 2.0,
        cx + span / 2.0,
        cy - span / 2.0,
        cy + span / 2.0,
    );

    let canvas = BitMapBackend::new(path, (1000, 1090)).into_drawing_area();
    canvas.fill(&WHITE)?;
    let (root, footer) = canvas.split_vertically(1055);
    let title = format!(
        "{} · seed {} · {} ticks ({:.1} s) · {} link",
        log.scenario,
        log.seed,
        log.ticks.len(),
        log.ticks.len() as f64 * log.dt,
        log.link
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(16)
        .x_label_area_size(55)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;

    // Zones first, so the paths lie on top.
    for (i, (z, truth)) in s
        .sensing_zones
        .iter()
        .zip(&log.world.sensing_zones)
        .enumerate()
    {
        let disc = chart.draw_series(std::iter::once(Polygon::new(
            circle(truth.centre, truth.radius),
            SENSING.mix(0.22).filled(),
        )))?;
        if i == 0 {
            disc.label("sensing zone: true disc").legend(|(x, y)| {
                Rectangle::new([(x, y - 6), (x + 18, y + 6)], SENSING.mix(0.3).filled())
            });
        }
        draw_uncertainty(&mut chart, z.mean, &z.cov, SENSING, i == 0, "sensing")?;
    }
    for (i, (z, truth)) in s.comm_zones.iter().zip(&log.world.comm_zones).enumerate() {
        let disc = chart.draw_series(std::iter::once(Polygon::new(
            circle(truth.centre, truth.delta * mean_c_star),
            COMM.mix(0.10).filled(),
        )))?;
        if i == 0 {
            disc.label("jammer: true position, disc δ2·mean c*")
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 18, y + 6)], COMM.mix(0.3).filled())
                });
        }
        chart.draw_series(std::iter::once(TriangleMarker::new(
            (truth.centre.x, truth.centre.y),
            7,
            COMM.filled(),
        )))?;
        draw_uncertainty(&mut chart, z.mean, &z.cov, COMM, i == 0, "jammer")?;
    }

    for j in 0..s.targets.len() {
        let path: Vec<(f64, f64)> = log
            .ticks
            .iter()
            .map(|t| (t.targets[j].truth.x, t.targets[j].truth.y))
            .collect();
        let series = chart.draw_series(LineSeries::new(path.clone(), BLACK.stroke_width(2)))?;
        if j == 0 {
            series
                .label("targets")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLACK.stroke_width(2)));
        }
        if let Some(&p) = path.first() {
            chart.draw_series(std::iter::once(Circle::new(p, 5, BLACK.stroke_width(2))))?;
        }
        if let Some(&p) = path.last() {
            chart.draw_series(std::iter::once(Circle::new(p, 5, BLACK.filled())))?;
        }
    }
    for i in 0..n_robots {
        let colour = robot_colour(i, n_robots);
        let path: Vec<(f64, f64)> = log
            .ticks
            .iter()
            .map(|t| (t.robots[i].position.x, t.robots[i].position.y))
            .collect();
        // Segment by segment: plotters joins a thick polyline with spikes at sharp turns.
        chart
            .draw_series(
                path.windows(2)
                    .map(|w| PathElement::new(vec![w[0], w[1]], colour.stroke_width(3))),
            )?
            .label(format!("robot {i}"))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(3)));
        if let Some(&p) = path.first() {
            chart.draw_series(std::iter::once(Circle::new(p, 6, colour.stroke_width(2))))?;
        }
        if let Some(&p) = path.last() {
            chart.draw_series(std::iter::once(Circle::new(p, 6, colour.filled())))?;
        }
        // Jammed ticks: a red cross on the path.
        chart.draw_series(
            log.ticks
                .iter()
                .filter(|t| t.robots[i].jammed || t.robots[i].attacked)
                .map(|t| {
                    Cross::new(
                        (t.robots[i].position.x, t.robots[i].position.y),
                        4,
                        RED.stroke_width(2),
                    )
                }),
        )?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 17))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()?;
    footer.draw(&Text::new(
        "○ start  ● end  × jammed or in a sensing disc; dashed: the zone's mean with its 1σ and 2σ ellipses",
        (20, 8),
        ("sans-serif", 16).into_font(),
    ))?;
    canvas.present()?;
    Ok(())
}

fn draw_uncertainty<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    mean: [f64; 2],
    cov: &[[f64; 2]; 2],
    colour: RGBColor,
    label: bool,
    what: &str,
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    for (k, width) in [(1.0, 2), (2.0, 1)] {
        let pts = ellipse(mean, cov, k);
        // Dashed: every other segment.
        let dashes = pts
            .windows(2)
            .step_by(2)
            .map(|w| PathElement::new(vec![w[0], w[1]], colour.stroke_width(width)));
        let s = chart.draw_series(dashes)?;
        if label && k == 1.0 {
            s.label(format!("{what}: mean μ, 1σ and 2σ"))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 6, y)], colour.stroke_width(2))
                });
        }
    }
    chart.draw_series(std::iter::once(Cross::new(
        (mean[0], mean[1]),
        6,
        colour.stroke_width(2),
    )))?;
    Ok(())
}

/// `trace.png`: each target's covariance trace (from telemetry) over time.
pub fn traces(path: &Path, log: &RunLog) -> Result<(), Error> {
    register_font();
    let n_targets = log.ticks.first().map_or(0, |t| t.targets.len());
    let max = log
        .ticks
        .iter()
        .flat_map(|t| t.targets.iter().map(|g| g.trace))
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1e-3);
    let t_end = log.ticks.last().map_or(1.0, |t| t.time).max(log.dt);
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{} · seed {} · trace of each target's covariance",
                log.scenario, log.seed
            ),
            ("sans-serif", 24),
        )
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, 0.0..max * 1.05)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("trace (m²)")
        .label_style(("sans-serif", 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for j in 0..n_targets {
        let colour = Palette99::pick(j).to_rgba();
        let pts: Vec<(f64, f64)> = log
            .ticks
            .iter()
            .filter(|t| t.targets[j].trace.is_finite())
            .map(|t| (t.time, t.targets[j].trace))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, colour.stroke_width(2)))?
            .label(format!("target {j}"))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 18))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()?;
    root.present()?;
    Ok(())
}
