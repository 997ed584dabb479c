//! The two figures: `trajectories.png` (drawn like the paper's Fig. 2 and 3) and `trace.png`.
//!
//! Text is drawn with DejaVu Sans, compiled in (`assets/`, its licence beside it), so the plots
//! need no system fonts.

use std::path::Path;
use std::sync::Once;

use nalgebra::{Cholesky, Matrix2, Vector2};
use plotters::prelude::*;
use plotters::style::FontStyle;

use planner::risk::RiskZone;

use crate::report::count_u32;
use crate::report::motion::MotionLimits;
use crate::scenario::Scenario;
use crate::session::RunLog;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the compiled-in font once (every figure calls it first).
pub(crate) fn register_font() {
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
/// The standoff around each target: grey.
const STANDOFF: RGBColor = RGBColor(110, 110, 110);

/// Robot `i` of `n`: light to dark green.
fn robot_colour(i: usize, n: usize) -> RGBColor {
    let f = if n <= 1 {
        0.5
    } else {
        i as f64 / (n - 1) as f64
    };
    // f ∈ [0, 1], so the value lies between two channel values in 0..=255.
    #[allow(
        clippy::cast_possible_truncation,
        reason = "a value between two u8 channel values"
    )]
    let lerp = |a: f64, b: f64| (a + (b - a) * f) as u8;
    RGBColor(lerp(120.0, 0.0), lerp(210.0, 90.0), lerp(110.0, 30.0))
}

/// Points on the k-σ ellipse of N(μ, Σ): μ + k·L·(cos θ, sin θ), L Lᵀ = Σ.
pub(crate) fn ellipse(mean: [f64; 2], cov: &[[f64; 2]; 2], k: f64) -> Vec<(f64, f64)> {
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

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A run as the figures see it: the ticks of its log (every tick, or the decimated subset of a
/// long run, [`crate::report::stream::Snapshots`]), the ticks it ran, and its mean c* (over
/// every robot-tick, whatever was kept).
#[derive(Debug, Clone, Copy)]
pub struct Drawn<'a> {
    /// The log; its `ticks` are the ones drawn.
    pub log: &'a RunLog,
    /// Ticks the run ran (the title's count).
    pub ticks_run: usize,
    /// The mean c* over every robot-tick (m): a jammer's disc is drawn at δ2 × it.
    pub mean_c_star: f64,
}

impl<'a> Drawn<'a> {
    /// A log that keeps every tick.
    pub fn of(log: &'a RunLog) -> Drawn<'a> {
        Drawn {
            log,
            ticks_run: log.ticks.len(),
            mean_c_star: mean_c_star(log),
        }
    }
}

/// The radius drawn for a jammer's disc: δ2 × the run's mean c* (the real radius moves with
/// the neighbours).
fn mean_c_star(log: &RunLog) -> f64 {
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
}

/// A square view `(x0, x1, y0, y1)` that holds every path, the zones' 2σ ellipses and true
/// discs of all `runs`, with an 8 % margin.
fn view(runs: &[(Drawn<'_>, &Scenario)]) -> (f64, f64, f64, f64) {
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for (d, s) in runs {
        let (log, c_star) = (d.log, d.mean_c_star);
        for t in &log.ticks {
            pts.extend(t.robots.iter().map(|r| (r.position.x, r.position.y)));
            pts.extend(t.targets.iter().map(|g| (g.truth.x, g.truth.y)));
        }
        for (z, truth) in s.mission.sensing_zones.iter().zip(&log.world.sensing_zones) {
            pts.extend(ellipse(z.mean, &z.cov, 2.0));
            pts.extend(circle(truth.centre, truth.radius));
        }
        for (z, truth) in s.mission.comm_zones.iter().zip(&log.world.comm_zones) {
            pts.extend(ellipse(z.mean, &z.cov, 2.0));
            pts.extend(circle(truth.centre, truth.delta * c_star));
        }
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
    let span = (x1 - x0).max(y1 - y0).max(1.0) * 1.08;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (
        cx - span / 2.0,
        cx + span / 2.0,
        cy - span / 2.0,
        cy + span / 2.0,
    )
}

/// The keep-out boundary the run's planner enforced around each zone's mean (eqs. 11 and 13):
/// the points x = μ − ρ(a)·a, over unit directions a, where
/// ρ(a) = b + c·√(aᵀΣa), b = r (sensing) or δ₂ × the run's mean c* (jammer), and c the
/// planner's margin factor. The Σ and c are those of the run's variant (`--planner`): none
/// for risk-neutral, k·σ_max for worst-case.
fn keep_out(d: Drawn<'_>, s: &Scenario) -> Vec<(Vec<(f64, f64)>, RGBColor)> {
    let log = d.log;
    let mut zones: Vec<(RiskZone<f64>, f64, RGBColor)> = Vec::new();
    // A loaded scenario's config is valid; without one there is no boundary to draw.
    let Ok(mut cfg) = s.config() else {
        return Vec::new();
    };
    log.planner.planner_config(&mut cfg);
    let c_star = d.mean_c_star;
    for z in &cfg.sensing_zones {
        zones.push((RiskZone::sensing(z), z.radius, SENSING));
    }
    for z in &cfg.comm_zones {
        zones.push((RiskZone::comm(z), z.delta * c_star, COMM));
    }
    zones
        .into_iter()
        .map(|(z, b, colour)| (keep_out_points(&z, b, 96), colour))
        .collect()
}

/// `segments` + 1 points of a keep-out boundary (eqs. 11 and 13) around `z`'s mean:
/// x = μ − ρ(a)·a over unit directions a, ρ(a) = b + c·√(aᵀΣa) ([`keep_out`]'s docs).
#[allow(clippy::cast_precision_loss, reason = "a few hundred segment indices")]
pub(crate) fn keep_out_points(z: &RiskZone<f64>, b: f64, segments: usize) -> Vec<(f64, f64)> {
    (0..=segments)
        .map(|k| {
            let th = k as f64 / segments as f64 * std::f64::consts::TAU;
            let a = Vector2::new(th.cos(), th.sin());
            let rho = b + z.c * a.dot(&(z.cov * a)).sqrt();
            let p = z.mean - a * rho;
            (p.x, p.y)
        })
        .collect()
}

/// Draws the zones and the paths of ticks `0..upto` of a run: each zone's mean with its 1σ
/// and 2σ ellipses and its true disc, target paths in black, robot paths in shades of green
/// (start ○, position at `upto` ●, red × on ticks jammed or inside a sensing disc). With a
/// `standoff` d, a thin grey circle of radius d around each target where it is at `upto`. With
/// `legend`, the series get legend labels.
fn draw_world<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    d: Drawn<'_>,
    s: &Scenario,
    upto: usize,
    legend: bool,
    standoff: Option<f64>,
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    let n_robots = s.robots.len();
    let (log, c_star) = (d.log, d.mean_c_star);
    let ticks = &log.ticks[..upto.min(log.ticks.len())];
    // Zones first, so the paths lie on top.
    for (i, (z, truth)) in s
        .mission
        .sensing_zones
        .iter()
        .zip(&log.world.sensing_zones)
        .enumerate()
    {
        let disc = chart.draw_series(std::iter::once(Polygon::new(
            circle(truth.centre, truth.radius),
            SENSING.mix(0.22).filled(),
        )))?;
        if legend && i == 0 {
            disc.label("sensing zone: true disc").legend(|(x, y)| {
                Rectangle::new([(x, y - 6), (x + 18, y + 6)], SENSING.mix(0.3).filled())
            });
        }
        draw_uncertainty(chart, z.mean, &z.cov, SENSING, legend && i == 0, "sensing")?;
    }
    for (i, (z, truth)) in s
        .mission
        .comm_zones
        .iter()
        .zip(&log.world.comm_zones)
        .enumerate()
    {
        let disc = chart.draw_series(std::iter::once(Polygon::new(
            circle(truth.centre, truth.delta * c_star),
            COMM.mix(0.10).filled(),
        )))?;
        if legend && i == 0 {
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
        draw_uncertainty(chart, z.mean, &z.cov, COMM, legend && i == 0, "jammer")?;
    }

    for (i, (pts, colour)) in keep_out(d, s).into_iter().enumerate() {
        // Dotted: every third segment.
        let dots = pts
            .windows(2)
            .step_by(3)
            .map(|w| PathElement::new(vec![w[0], w[1]], colour.stroke_width(2)));
        let series = chart.draw_series(dots)?;
        if legend && i == 0 {
            series
                .label("the planner's keep-out boundary (eqs. 11, 13)")
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 4, y)], colour.stroke_width(2))
                });
        }
    }
    for j in 0..s.targets.len() {
        let path: Vec<(f64, f64)> = ticks
            .iter()
            .map(|t| (t.targets[j].truth.x, t.targets[j].truth.y))
            .collect();
        let series = chart.draw_series(LineSeries::new(path.clone(), BLACK.stroke_width(2)))?;
        if legend && j == 0 {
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
        if let (Some(d), Some(&(x, y))) = (standoff, path.last()) {
            let ring = chart.draw_series(std::iter::once(PathElement::new(
                circle(Vector2::new(x, y), d),
                STANDOFF.stroke_width(1),
            )))?;
            if legend && j == 0 {
                ring.label(format!("standoff {d} m")).legend(|(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], STANDOFF.stroke_width(1))
                });
            }
        }
    }
    for i in 0..n_robots {
        let colour = robot_colour(i, n_robots);
        let path: Vec<(f64, f64)> = ticks
            .iter()
            .map(|t| (t.robots[i].position.x, t.robots[i].position.y))
            .collect();
        // Segment by segment: plotters joins a thick polyline with spikes at sharp turns.
        let series = chart.draw_series(
            path.windows(2)
                .map(|w| PathElement::new(vec![w[0], w[1]], colour.stroke_width(3))),
        )?;
        if legend {
            series.label(format!("robot {i}")).legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(3))
            });
        }
        if let Some(&p) = path.first() {
            chart.draw_series(std::iter::once(Circle::new(p, 6, colour.stroke_width(2))))?;
        }
        if let Some(&p) = path.last() {
            chart.draw_series(std::iter::once(Circle::new(p, 6, colour.filled())))?;
        }
        // Attacked ticks: a red cross on the path.
        chart.draw_series(
            ticks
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
    Ok(())
}

/// `trajectories.png`: the whole run, drawn (by `draw_world`) like the paper's Fig. 2 and 3,
/// with the scenario's standoff ([`MotionLimits::of`]) around each target's final position.
pub fn trajectories(path: &Path, log: &RunLog, s: &Scenario) -> Result<(), Error> {
    trajectories_of(path, Drawn::of(log), s)
}

/// `trajectories.png` of a run as [`Drawn`] (a long run's decimated ticks).
pub fn trajectories_of(path: &Path, d: Drawn<'_>, s: &Scenario) -> Result<(), Error> {
    trajectories_with(path, d, s, MotionLimits::of(s).standoff)
}

fn trajectories_with(
    path: &Path,
    d: Drawn<'_>,
    s: &Scenario,
    standoff: Option<f64>,
) -> Result<(), Error> {
    register_font();
    let log = d.log;
    let (x0, x1, y0, y1) = view(&[(d, s)]);
    let canvas = BitMapBackend::new(path, (1000, 1110)).into_drawing_area();
    canvas.fill(&WHITE)?;
    let (root, footer) = canvas.split_vertically(1055);
    let title = format!(
        "{} · {} · seed {} · {} ticks ({:.1} s) · {} link",
        log.scenario,
        log.planner,
        log.seed,
        d.ticks_run,
        d.ticks_run as f64 * log.dt,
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
    draw_world(&mut chart, d, s, log.ticks.len(), true, standoff)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 17))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()?;
    for (k, line) in (0i32..).zip(FOOTER) {
        footer.draw(&Text::new(
            line,
            (20, 6 + 22 * k),
            ("sans-serif", 16).into_font(),
        ))?;
    }
    canvas.present()?;
    Ok(())
}

const FOOTER: [&str; 2] = [
    "○ start  ● end  × jammed or in a sensing disc;  dashed: the zone's mean with its 1σ and 2σ ellipses;",
    "dotted: the planner's keep-out boundary (a jammer's at the run's mean c*)",
];

/// A figure like the paper's Fig. 2 and 3: one row per run (`rows`: label, log, scenario), one
/// column per snapshot time (s), each panel the run up to that time; one view for all panels.
pub fn snapshot_grid(
    path: &Path,
    title: &str,
    rows: &[(&str, &RunLog, &Scenario)],
    snapshots: &[f64],
) -> Result<(), Error> {
    register_font();
    let runs: Vec<(Drawn<'_>, &Scenario)> =
        rows.iter().map(|(_, l, s)| (Drawn::of(l), *s)).collect();
    let (x0, x1, y0, y1) = view(&runs);
    let (panel, cols) = (440u32, count_u32(snapshots.len().max(1)));
    let (width, height) = (panel * cols, panel * count_u32(rows.len()) + 100);
    let canvas = BitMapBackend::new(path, (width, height)).into_drawing_area();
    canvas.fill(&WHITE)?;
    let (head, rest) = canvas.split_vertically(48);
    let (grid, footer) = rest.split_vertically(height - 48 - 52);
    head.draw(&Text::new(
        title.to_string(),
        (16, 12),
        ("sans-serif", 24).into_font(),
    ))?;
    let panels = grid.split_evenly((rows.len(), snapshots.len().max(1)));
    for (r, (label, log, s)) in rows.iter().enumerate() {
        for (c, &t) in snapshots.iter().enumerate() {
            #[allow(
                clippy::cast_possible_truncation,
                reason = "saturating (NaN to 0), then clamped to the log"
            )]
            let upto = ((t / log.dt).round() as usize).clamp(1, log.ticks.len().max(1));
            let mut chart = ChartBuilder::on(&panels[r * snapshots.len() + c])
                .caption(
                    format!("{label} · t = {:.0} s", upto as f64 * log.dt),
                    ("sans-serif", 17),
                )
                .margin(6)
                .x_label_area_size(24)
                .y_label_area_size(30)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .label_style(("sans-serif", 12))
                .light_line_style(RGBColor(238, 238, 238))
                .draw()?;
            draw_world(
                &mut chart,
                runs[r].0,
                s,
                upto,
                false,
                MotionLimits::of(s).standoff,
            )?;
        }
    }
    for (k, line) in (0i32..).zip(FOOTER) {
        footer.draw(&Text::new(
            line,
            (16, 4 + 21 * k),
            ("sans-serif", 15).into_font(),
        ))?;
    }
    canvas.present()?;
    Ok(())
}

fn draw_uncertainty<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    mean: [f64; 2],
    cov: &[[f64; 2]; 2],
    colour: RGBColor,
    label: bool,
    what: &str,
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    for (i, (k, width)) in [(1.0, 2), (2.0, 1)].into_iter().enumerate() {
        let pts = ellipse(mean, cov, k);
        // Dashed: every other segment.
        let dashes = pts
            .windows(2)
            .step_by(2)
            .map(|w| PathElement::new(vec![w[0], w[1]], colour.stroke_width(width)));
        let s = chart.draw_series(dashes)?;
        if label && i == 0 {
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
    traces_of(path, Drawn::of(log))
}

/// `trace.png` of a run as [`Drawn`] (a long run's decimated ticks).
pub fn traces_of(path: &Path, d: Drawn<'_>) -> Result<(), Error> {
    register_font();
    let log = d.log;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::DEFAULT_SCENARIO;
    use crate::session::RunOptions;

    #[test]
    fn the_trajectories_draw_the_standoff_when_there_is_one() {
        let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        let mut opts = RunOptions::for_scenario(&s);
        opts.ticks = 10;
        let log = crate::report::metrics::run_inproc(&s, &opts).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let (without, with) = (dir.path().join("a.png"), dir.path().join("b.png"));
        trajectories_with(&without, Drawn::of(&log), &s, None).unwrap();
        trajectories(&with, &log, &s).unwrap();
        let (a, b) = (
            std::fs::read(&without).unwrap(),
            std::fs::read(&with).unwrap(),
        );
        assert!(b.starts_with(&[0x89, b'P', b'N', b'G']));
        // The flyable formulation's default standoff is the one drawn.
        assert_eq!(MotionLimits::of(&s).standoff, Some(0.5));
        assert_ne!(a, b, "the standoff rings and their legend entry are drawn");
    }
}
