//! The map of a run up to a tick: the zones (true discs, means with their 1σ and 2σ ellipses,
//! the planner's keep-out boundaries), the target and robot paths with their markers, and the
//! legend that explains them ([`legend_entries`], in the same styles).

use nalgebra::Vector2;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use planner::risk::RiskZone;

use super::frames::{PlotRun, PlotTick};
use super::geometry::{circle, ellipse, keep_out_points, thin, SEGMENTS};
use super::style::{
    dashed, dotted, draw_mark, robot_colour, Mark, Sample, COMM, GREY, ROBOT_WIDTH, SENSING,
    TARGET, TARGET_WIDTH,
};
use super::Error;
use crate::report::motion::MotionLimits;

/// A map's chart: metres on both axes.
pub(super) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A keep-out boundary to draw: its points and colour.
type Boundary = (Vec<(f64, f64)>, RGBColor);

/// The keep-out boundaries the run's planner enforced at tick `at` (eqs. 11 and 13): one per
/// sensing zone, in the zone's colour (b = r), and one per jammer and robot with neighbours,
/// in the robot's colour, at that tick's c*ᵢ (b = δ₂·c*ᵢ). The Σ and margin factor are those of
/// the run's variant (none for risk-neutral, k·σ_max for worst-case).
fn keep_outs(run: &PlotRun<'_>, at: Option<&PlotTick>) -> Vec<Boundary> {
    // A loaded scenario's config is valid; without one there is no boundary to draw.
    let Ok(mut cfg) = run.scenario.config() else {
        return Vec::new();
    };
    run.planner.planner_config(&mut cfg);
    let mut out: Vec<Boundary> = cfg
        .sensing_zones
        .iter()
        .map(|z| {
            let pts = keep_out_points(&RiskZone::sensing(z), z.radius, SEGMENTS);
            (pts, SENSING)
        })
        .collect();
    if let Some(t) = at {
        for z in &cfg.comm_zones {
            let rz = RiskZone::comm(z);
            for (i, r) in t.robots.iter().enumerate().filter(|(_, r)| r.c_star > 0.0) {
                let pts = keep_out_points(&rz, z.delta * r.c_star, SEGMENTS);
                out.push((pts, robot_colour(i)));
            }
        }
    }
    out
}

/// Every point the map may draw over the whole run: the paths, the zones' 2σ ellipses, their
/// true discs and keep-outs at the largest c* drawn (the view holds them all).
pub(super) fn extent(run: &PlotRun<'_>) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for t in &run.ticks {
        pts.extend(t.robots.iter().map(|r| (r.position.x, r.position.y)));
        pts.extend(t.targets.iter().map(|g| (g.truth.x, g.truth.y)));
    }
    let s = run.scenario;
    for (z, truth) in s.mission.sensing_zones.iter().zip(&run.sensing) {
        pts.extend(ellipse(z.mean, &z.cov, 2.0));
        pts.extend(circle(truth.centre, truth.radius));
    }
    // The tick whose robots have the largest c*: every jammer disc and keep-out grows with c*.
    let widest = run.ticks.iter().max_by(|a, b| {
        let m = |t: &PlotTick| t.robots.iter().map(|r| r.c_star).fold(0.0, f64::max);
        m(a).total_cmp(&m(b))
    });
    let c_max = widest.map_or(0.0, |t| {
        t.robots.iter().map(|r| r.c_star).fold(0.0, f64::max)
    });
    for (z, truth) in s.mission.comm_zones.iter().zip(&run.comm) {
        pts.extend(ellipse(z.mean, &z.cov, 2.0));
        pts.extend(circle(truth.centre, truth.delta * c_max));
    }
    for (b, _) in keep_outs(run, widest) {
        pts.extend(b);
    }
    // The standoff rings around the targets, and room for their labels.
    let ring = MotionLimits::of(s).standoff.unwrap_or(0.0) + 0.3;
    for t in &run.ticks {
        for g in &t.targets {
            pts.extend([
                (g.truth.x - ring, g.truth.y - ring),
                (g.truth.x + ring, g.truth.y + ring),
            ]);
        }
    }
    pts
}

/// Draws the map of ticks `0..upto` of `run` on `chart`: zones first, then the keep-outs
/// (at tick `upto`'s c*), the target paths (black, □ start, ■ now, `T<j>`), the robot paths
/// (palette colours, ○ start, ● now, `R<i>`, × on ticks jammed or in a sensing disc). With a
/// `standoff` d, a grey circle of radius d around each target where it is at `upto`. Paths
/// are thinned to one point per `step` m.
pub(super) fn draw_world<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    run: &PlotRun<'_>,
    upto: usize,
    standoff: Option<f64>,
    step: f64,
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    let s = run.scenario;
    let ticks = &run.ticks[..upto.min(run.ticks.len())];
    let now = ticks.last();
    let area = chart.plotting_area().clone();
    for (z, truth) in s.mission.sensing_zones.iter().zip(&run.sensing) {
        area.draw(&Polygon::new(
            circle(truth.centre, truth.radius),
            SENSING.mix(0.25).filled(),
        ))?;
        draw_uncertainty(&area, z.mean, &z.cov, SENSING)?;
    }
    for (z, truth) in s.mission.comm_zones.iter().zip(&run.comm) {
        for r in now
            .iter()
            .flat_map(|t| &t.robots)
            .filter(|r| r.c_star > 0.0)
        {
            area.draw(&Polygon::new(
                circle(truth.centre, truth.delta * r.c_star),
                COMM.mix(0.10).filled(),
            ))?;
        }
        draw_uncertainty(&area, z.mean, &z.cov, COMM)?;
        draw_mark(
            &area,
            (truth.centre.x, truth.centre.y),
            Mark::Triangle,
            COMM,
            6,
        )?;
    }
    for (pts, colour) in keep_outs(run, now) {
        dotted(&area, pts, colour)?;
    }
    let label = ("sans-serif", 16).into_font();
    for j in 0..s.targets.len() {
        let path: Vec<(f64, f64)> = ticks
            .iter()
            .filter_map(|t| t.targets.get(j).map(|g| (g.truth.x, g.truth.y)))
            .collect();
        let path = thin(&path, step);
        // Segment by segment: plotters joins a thick polyline with spikes at sharp turns.
        for w in path.windows(2) {
            area.draw(&PathElement::new(
                vec![w[0], w[1]],
                TARGET.stroke_width(TARGET_WIDTH),
            ))?;
        }
        if let Some(&p) = path.first() {
            draw_mark(&area, p, Mark::SquareOpen, TARGET, 5)?;
        }
        if let Some(&p) = path.last() {
            draw_mark(&area, p, Mark::SquareFilled, TARGET, 5)?;
            area.draw(&(EmptyElement::at(p) + Text::new(format!("T{j}"), (8, 4), label.clone())))?;
            if let Some(d) = standoff {
                area.draw(&PathElement::new(
                    circle(Vector2::new(p.0, p.1), d),
                    GREY.stroke_width(1),
                ))?;
            }
        }
    }
    for i in 0..s.robots.len() {
        let colour = robot_colour(i);
        let all: Vec<(f64, f64)> = ticks
            .iter()
            .filter_map(|t| t.robots.get(i).map(|r| (r.position.x, r.position.y)))
            .collect();
        let path = thin(&all, step);
        // Segment by segment: plotters joins a thick polyline with spikes at sharp turns.
        for w in path.windows(2) {
            area.draw(&PathElement::new(
                vec![w[0], w[1]],
                colour.stroke_width(ROBOT_WIDTH),
            ))?;
        }
        for t in ticks {
            if let Some(r) = t.robots.get(i).filter(|r| r.hit) {
                draw_mark(&area, (r.position.x, r.position.y), Mark::Cross, TARGET, 4)?;
            }
        }
        if let Some(&p) = path.first() {
            draw_mark(&area, p, Mark::CircleOpen, colour, 6)?;
        }
        if let Some(&p) = path.last() {
            draw_mark(&area, p, Mark::CircleFilled, colour, 6)?;
            area.draw(
                &(EmptyElement::at(p) + Text::new(format!("R{i}"), (8, -20), label.clone())),
            )?;
        }
    }
    Ok(())
}

/// A zone's mean (+) with its 1σ (2 px) and 2σ (1 px) ellipses, dashed.
fn draw_uncertainty<DB: DrawingBackend, CT>(
    area: &DrawingArea<DB, CT>,
    mean: [f64; 2],
    cov: &[[f64; 2]; 2],
    colour: RGBColor,
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
    CT: CoordTranslate<From = (f64, f64)>,
{
    dashed(area, ellipse(mean, cov, 1.0), colour, 2)?;
    dashed(area, ellipse(mean, cov, 2.0), colour, 1)?;
    draw_mark(area, (mean[0], mean[1]), Mark::Plus, colour, 6)?;
    Ok(())
}

/// The legend of the map of `run`, in the styles [`draw_world`] uses.
pub(super) fn legend_entries(run: &PlotRun<'_>, standoff: Option<f64>) -> Vec<(Sample, String)> {
    let s = run.scenario;
    let mut e: Vec<(Sample, String)> = (0..s.robots.len())
        .map(|i| {
            (
                Sample::LineMark(robot_colour(i), ROBOT_WIDTH, Mark::CircleFilled),
                format!("robot R{i}"),
            )
        })
        .collect();
    let n = s.targets.len();
    let targets = match n {
        1 => "target T0".to_string(),
        _ => format!("targets T0–T{}", n - 1),
    };
    e.push((
        Sample::LineMark(TARGET, TARGET_WIDTH, Mark::SquareFilled),
        targets,
    ));
    e.push((
        Sample::Marks(vec![(Mark::CircleOpen, GREY), (Mark::SquareOpen, GREY)]),
        "start".into(),
    ));
    e.push((
        Sample::Marks(vec![(Mark::CircleFilled, GREY), (Mark::SquareFilled, GREY)]),
        "at the time drawn".into(),
    ));
    e.push((
        Sample::Marks(vec![(Mark::Cross, TARGET)]),
        "robot jammed or in a sensing disc".into(),
    ));
    if let Some(d) = standoff {
        e.push((Sample::Line(GREY, 1), format!("standoff {d} m")));
    }
    if !s.mission.sensing_zones.is_empty() {
        e.push((
            Sample::Fill(SENSING, 0.25),
            "sensing zone: true disc".into(),
        ));
        e.push((
            Sample::Dashed(SENSING, 2),
            "  mean +, 1σ and 2σ (thin) ellipses".into(),
        ));
        e.push((
            Sample::Dotted(SENSING),
            "  keep-out boundary (eq. 11)".into(),
        ));
    }
    if !s.mission.comm_zones.is_empty() {
        e.push((
            Sample::Marks(vec![(Mark::Triangle, COMM)]),
            "jammer: true position".into(),
        ));
        e.push((
            Sample::Fill(COMM, 0.12),
            "  jamming disc δ₂·c*ᵢ of each robot".into(),
        ));
        e.push((
            Sample::Dashed(COMM, 2),
            "  mean +, 1σ and 2σ (thin) ellipses".into(),
        ));
        e.push((
            Sample::Dotted(robot_colour(0)),
            "  keep-out at robot i's c*ᵢ (eq. 13),".into(),
        ));
        e.push((Sample::Heading, "       in the robot's colour".into()));
        e.push((
            Sample::Heading,
            "c*ᵢ: the tick drawn's (farthest neighbour)".into(),
        ));
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plot::PlotRobot;
    use crate::scenario::{Scenario, DEFAULT_SCENARIO};
    use crate::session::RunOptions;

    #[test]
    fn a_jammer_keep_out_is_drawn_at_the_tick_s_c_star_for_each_robot_with_neighbours() {
        let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        let mut opts = RunOptions::for_scenario(&s);
        opts.ticks = 2;
        let log = crate::report::metrics::run_inproc(&s, &opts).unwrap();
        let run = PlotRun::of_log(&log, &s);
        let mut tick = run.ticks[0].clone();
        let c = [2.0, 0.0, 3.0, 2.5];
        for (r, c) in tick.robots.iter_mut().zip(c) {
            *r = PlotRobot { c_star: c, ..*r };
        }
        let b = keep_outs(&run, Some(&tick));
        let (n_s, n_c) = (s.mission.sensing_zones.len(), s.mission.comm_zones.len());
        assert!(n_c > 0);
        // Robot 1 has no neighbour (c* = 0): no boundary for it.
        assert_eq!(b.len(), n_s + 3 * n_c);
        let mut cfg = s.config().unwrap();
        run.planner.planner_config(&mut cfg);
        let z = &cfg.comm_zones[0];
        let mean = RiskZone::comm(z).mean;
        for (k, (i, c)) in [(0, 2.0), (2, 3.0), (3, 2.5)].into_iter().enumerate() {
            let (pts, colour) = &b[n_s + k];
            assert_eq!(*colour, robot_colour(i));
            // Every point lies at least δ₂·c*ᵢ from the mean (ρ(a) = b + c·√(aᵀΣa) ≥ b).
            let nearest = pts
                .iter()
                .map(|p| (Vector2::new(p.0, p.1) - mean).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(nearest >= z.delta * c - 1e-9, "robot {i}: {nearest}");
            assert!(nearest < z.delta * c + 10.0);
        }
    }
}
