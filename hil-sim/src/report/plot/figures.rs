//! The still figures: `trajectories` (the map of a whole run), `trace` (each target's
//! covariance trace over time) and an experiment's snapshot grid (rows of runs, columns of
//! times, like the paper's Fig. 2 and 3). Each is a `Figure`, written as PNG and SVG.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::frames::PlotRun;
use super::geometry::View;
use super::style::{legend, legend_height, target_colour, Sample, AXIS, GRID, TICKS, TITLE};
use super::world::{draw_world, extent, legend_entries, Chart};
use super::{save, Error, Figure};
use crate::report::count_u32;
use crate::report::motion::MotionLimits;
use crate::scenario::Scenario;
use crate::session::RunLog;

/// Width of the legend column (px).
const LEGEND_W: u32 = 390;
/// Height kept for a figure's title (px).
const HEAD: u32 = 44;

/// A map's axes: major grid lines only, six labels a side at most.
fn map_mesh<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    ticks: u32,
    desc: bool,
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    let mut mesh = chart.configure_mesh();
    mesh.max_light_lines(0)
        .bold_line_style(GRID)
        .x_labels(6)
        .y_labels(6)
        .label_style(("sans-serif", ticks));
    if desc {
        mesh.x_desc("x (m)")
            .y_desc("y (m)")
            .axis_desc_style(("sans-serif", AXIS));
    }
    mesh.draw()?;
    Ok(())
}

/// A run's heading: scenario · planner · seed · ticks (s) · link.
fn heading(run: &PlotRun<'_>) -> String {
    #[allow(clippy::cast_precision_loss, reason = "tick counts below 2^53")]
    let seconds = run.ticks_run as f64 * run.dt;
    format!(
        "{} · {} · seed {} · {} ticks ({seconds:.1} s) · {} link",
        run.name, run.planner, run.seed, run.ticks_run, run.link
    )
}

/// The map of a run up to drawn tick `upto`, its legend to the right.
pub(crate) struct Map<'r, 'a> {
    pub(crate) run: &'r PlotRun<'a>,
    pub(crate) upto: usize,
    /// The title; `None`: [`heading`] (and the time drawn when not the end).
    pub(crate) title: Option<String>,
    view: View,
    plot_w: u32,
    plot_h: u32,
    standoff: Option<f64>,
}

/// The label areas of a map (px): y labels, x labels.
const Y_AREA: u32 = 72;
const X_AREA: u32 = 62;
const MARGIN: u32 = 14;

impl<'r, 'a> Map<'r, 'a> {
    /// The map of `run`, `plot_w` px wide, drawn up to drawn tick `upto`.
    pub(crate) fn new(run: &'r PlotRun<'a>, upto: usize, plot_w: u32) -> Map<'r, 'a> {
        let (view, plot_h) = View::around(extent(run)).fit(plot_w, 0.45, 1.25);
        Map {
            run,
            upto,
            title: None,
            view,
            plot_w,
            plot_h,
            standoff: MotionLimits::of(run.scenario).standoff,
        }
    }
}

impl Figure for Map<'_, '_> {
    fn size(&self) -> (u32, u32) {
        let entries = legend_entries(self.run, self.standoff).len();
        let h = (HEAD + self.plot_h + X_AREA + 2 * MARGIN).max(HEAD + legend_height(entries) + 20);
        (Y_AREA + self.plot_w + 2 * MARGIN + LEGEND_W, h)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), Error>
    where
        DB::ErrorType: 'static,
    {
        let run = self.run;
        let (w, _) = self.size();
        let (head, body) = root.split_vertically(HEAD);
        let mut title = self.title.clone().unwrap_or_else(|| heading(run));
        let last = run.ticks.len();
        if self.upto < last {
            if let Some(t) = run.ticks.get(self.upto.saturating_sub(1)) {
                title += &format!(" · t = {:.1} s", t.time);
            }
        }
        head.draw(&Text::new(
            title,
            (16, 12),
            ("sans-serif", TITLE).into_font(),
        ))?;
        let (map, key) = body.split_horizontally(w - LEGEND_W);
        let map = map.shrink((0, 0), (w - LEGEND_W, self.plot_h + X_AREA + 2 * MARGIN));
        let v = self.view;
        let mut chart = ChartBuilder::on(&map)
            .margin(MARGIN)
            .x_label_area_size(X_AREA)
            .y_label_area_size(Y_AREA)
            .build_cartesian_2d(v.x0..v.x1, v.y0..v.y1)?;
        map_mesh(&mut chart, TICKS, true)?;
        let step = (v.x1 - v.x0) / f64::from(self.plot_w);
        draw_world(&mut chart, run, self.upto, self.standoff, step)?;
        legend(
            &key.margin(MARGIN, 0, 0, 0),
            &legend_entries(run, self.standoff),
        )?;
        Ok(())
    }
}

/// `trajectories.png` and `.svg`: the whole run (every tick of a log).
pub fn trajectories(path: &Path, log: &RunLog, s: &Scenario) -> Result<(), Error> {
    trajectories_of(path, &PlotRun::of_log(log, s))
}

/// `trajectories.png` and `.svg` of a [`PlotRun`] (a long run's decimated ticks).
pub fn trajectories_of(path: &Path, run: &PlotRun<'_>) -> Result<(), Error> {
    save(path, &Map::new(run, run.ticks.len(), 820))
}

/// Each target's covariance trace over time.
struct Traces<'r, 'a> {
    run: &'r PlotRun<'a>,
}

impl Figure for Traces<'_, '_> {
    fn size(&self) -> (u32, u32) {
        (1100, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), Error>
    where
        DB::ErrorType: 'static,
    {
        let run = self.run;
        let n = run.scenario.targets.len();
        let traces = || {
            run.ticks
                .iter()
                .flat_map(|t| t.targets.iter().map(|g| g.trace))
                .filter(|v| v.is_finite())
        };
        let max = traces().fold(0.0, f64::max).max(1e-3);
        let t0 = run.ticks.first().map_or(0.0, |t| t.time);
        let t1 = run.ticks.last().map_or(1.0, |t| t.time).max(t0 + run.dt);
        let (head, body) = root.split_vertically(HEAD);
        head.draw(&Text::new(
            format!(
                "{} · seed {} · trace of each target's covariance",
                run.name, run.seed
            ),
            (16, 12),
            ("sans-serif", TITLE).into_font(),
        ))?;
        let (plot, key) = body.split_horizontally(1100 - 220);
        let mut chart = ChartBuilder::on(&plot)
            .margin(MARGIN)
            .x_label_area_size(X_AREA)
            .y_label_area_size(Y_AREA + 8)
            .build_cartesian_2d(t0..t1, 0.0..max * 1.05)?;
        chart
            .configure_mesh()
            .max_light_lines(0)
            .bold_line_style(GRID)
            .x_labels(8)
            .y_labels(6)
            .x_desc("t (s)")
            .y_desc("trace Σ (m²)")
            .axis_desc_style(("sans-serif", AXIS))
            .label_style(("sans-serif", TICKS))
            .draw()?;
        let mut entries = Vec::new();
        for j in 0..n {
            let colour = target_colour(j);
            // A tick without answer (NaN) breaks the line.
            let mut segment: Vec<(f64, f64)> = Vec::new();
            for t in &run.ticks {
                match t.targets.get(j).map(|g| g.trace) {
                    Some(v) if v.is_finite() => segment.push((t.time, v)),
                    _ => {
                        chart.draw_series(std::iter::once(PathElement::new(
                            std::mem::take(&mut segment),
                            colour.stroke_width(2),
                        )))?;
                    }
                }
            }
            chart.draw_series(std::iter::once(PathElement::new(
                segment,
                colour.stroke_width(2),
            )))?;
            entries.push((Sample::Line(colour, 2), format!("target T{j}")));
        }
        legend(&key.margin(MARGIN, 0, 0, 0), &entries)?;
        Ok(())
    }
}

/// `trace.png` and `.svg`: each target's covariance trace (from telemetry) over time.
pub fn traces(path: &Path, log: &RunLog, s: &Scenario) -> Result<(), Error> {
    traces_of(path, &PlotRun::of_log(log, s))
}

/// `trace.png` and `.svg` of a [`PlotRun`].
pub fn traces_of(path: &Path, run: &PlotRun<'_>) -> Result<(), Error> {
    save(path, &Traces { run })
}

/// An experiment's figure: one row per run, one column per snapshot time.
struct Grid<'r, 'a> {
    title: &'r str,
    rows: &'r [(&'r str, PlotRun<'a>)],
    snapshots: &'r [f64],
    view: View,
    panel_w: u32,
    panel_h: u32,
}

/// A panel's caption and label areas (px).
const PANEL_CAPTION: u32 = 30;
const PANEL_X: u32 = 34;
const PANEL_Y: u32 = 52;

impl Figure for Grid<'_, '_> {
    fn size(&self) -> (u32, u32) {
        let cols = count_u32(self.snapshots.len().max(1));
        let rows = count_u32(self.rows.len().max(1));
        let panel = (
            PANEL_Y + self.panel_w + 12,
            PANEL_CAPTION + self.panel_h + PANEL_X + 12,
        );
        let entries = self.rows.first().map_or(0, |(_, r)| {
            legend_entries(r, MotionLimits::of(r.scenario).standoff).len()
        });
        let h = (HEAD + panel.1 * rows).max(HEAD + legend_height(entries) + 20);
        (panel.0 * cols + LEGEND_W, h)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), Error>
    where
        DB::ErrorType: 'static,
    {
        let (w, _) = self.size();
        let (head, body) = root.split_vertically(HEAD);
        head.draw(&Text::new(
            self.title.to_string(),
            (16, 12),
            ("sans-serif", TITLE).into_font(),
        ))?;
        let (grid, key) = body.split_horizontally(w - LEGEND_W);
        let cols = self.snapshots.len().max(1);
        let panel_h = PANEL_CAPTION + self.panel_h + PANEL_X + 12;
        let grid = grid.shrink((0, 0), (w - LEGEND_W, panel_h * count_u32(self.rows.len())));
        let panels = grid.split_evenly((self.rows.len(), cols));
        let v = self.view;
        let step = (v.x1 - v.x0) / f64::from(self.panel_w);
        for (r, (label, run)) in self.rows.iter().enumerate() {
            for (c, &t) in self.snapshots.iter().enumerate() {
                let upto = run.upto(t);
                let shown = run
                    .ticks
                    .get(upto.saturating_sub(1))
                    .map_or(0.0, |k| k.time);
                let mut chart = ChartBuilder::on(&panels[r * cols + c])
                    .caption(format!("{label} · t = {shown:.0} s"), ("sans-serif", 18))
                    .margin(6)
                    .x_label_area_size(PANEL_X)
                    .y_label_area_size(PANEL_Y)
                    .build_cartesian_2d(v.x0..v.x1, v.y0..v.y1)?;
                map_mesh(&mut chart, 15, false)?;
                let standoff = MotionLimits::of(run.scenario).standoff;
                draw_world(&mut chart, run, upto, standoff, step)?;
            }
        }
        if let Some((_, run)) = self.rows.first() {
            let standoff = MotionLimits::of(run.scenario).standoff;
            let mut entries = legend_entries(run, standoff);
            entries.push((Sample::Heading, "x, y in metres".into()));
            legend(&key.margin(MARGIN, 0, 0, 0), &entries)?;
        }
        Ok(())
    }
}

/// A figure like the paper's Fig. 2 and 3 (`path` and its `.svg`): one row per run (`rows`:
/// label, log, scenario), one column per snapshot time (s), each panel the run up to that
/// time; one view, with equal scales, for all panels.
pub fn snapshot_grid(
    path: &Path,
    title: &str,
    rows: &[(&str, &RunLog, &Scenario)],
    snapshots: &[f64],
) -> Result<(), Error> {
    let runs: Vec<(&str, PlotRun<'_>)> = rows
        .iter()
        .map(|(l, log, s)| (*l, PlotRun::of_log(log, s)))
        .collect();
    let view = View::around(runs.iter().flat_map(|(_, r)| extent(r)));
    let (view, panel_h) = view.fit(380, 0.45, 1.25);
    save(
        path,
        &Grid {
            title,
            rows: &runs,
            snapshots,
            view,
            panel_w: 380,
            panel_h,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::DEFAULT_SCENARIO;
    use crate::session::RunOptions;

    fn fig3(ticks: u32) -> (Scenario, RunLog) {
        let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        let mut opts = RunOptions::for_scenario(&s);
        opts.ticks = ticks;
        let log = crate::report::metrics::run_inproc(&s, &opts).unwrap();
        (s, log)
    }

    #[test]
    fn the_map_is_written_as_png_and_svg_with_the_standoff_in_its_legend() {
        let (s, log) = fig3(10);
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("trajectories.png");
        trajectories(&png, &log, &s).unwrap();
        assert!(std::fs::read(&png)
            .unwrap()
            .starts_with(&[0x89, b'P', b'N', b'G']));
        let svg = std::fs::read_to_string(png.with_extension("svg")).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..40]);
        // The flyable formulation's default standoff is drawn and explained.
        assert_eq!(MotionLimits::of(&s).standoff, Some(0.5));
        assert!(svg.contains("standoff 0.5 m"));
        for i in 0..s.robots.len() {
            assert!(
                svg.contains(&format!("\nrobot R{i}\n")),
                "robot R{i} in the legend"
            );
        }
    }

    #[test]
    fn the_legend_lies_outside_the_plotting_area() {
        let (s, log) = fig3(10);
        let run = PlotRun::of_log(&log, &s);
        let map = Map::new(&run, run.ticks.len(), 820);
        let (w, _) = map.size();
        // The plotting area ends where the legend column starts.
        assert_eq!(w - LEGEND_W, Y_AREA + 820 + 2 * MARGIN);
    }
}
