//! `belief.png`: every zone's belief over a run (issue #13), one panel per zone: its 2σ ellipse
//! each time an attack moved it, light to dark blue, over the prior's (grey) and the true
//! centre (×).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::report::plot::{ellipse, register_font};
use crate::session::ZoneRecord;

type Error = Box<dyn std::error::Error>;

/// Ellipses drawn per zone at most (every k-th update beyond, the last always).
const MAX_ELLIPSES: usize = 16;
/// Panel size (px).
const PANEL: u32 = 600;

/// The beliefs of a run's ticks, as (time, per zone), in tick order: every tick, or only those
/// whose beliefs changed (the writer keeps only those).
pub type Beliefs = [(f64, Vec<ZoneRecord>)];

/// Writes `belief.png` of run `scenario`, `seed`; `false` (nothing written) when the run has
/// no zone.
pub fn belief_of(path: &Path, scenario: &str, seed: u64, ticks: &Beliefs) -> Result<bool, Error> {
    let n = ticks.first().map_or(0, |t| t.1.len());
    if n == 0 {
        return Ok(false);
    }
    register_font();
    let width = PANEL * u32::try_from(n).unwrap_or(1);
    let root = BitMapBackend::new(path, (width, PANEL + 40)).into_drawing_area();
    root.fill(&WHITE)?;
    let (title, body) = root.split_vertically(40);
    title.titled(
        &format!(
            "{} · seed {} · each zone's 2σ belief at its updates",
            scenario, seed
        ),
        ("sans-serif", 22),
    )?;
    for (zone, panel) in body.split_evenly((1, n)).iter().enumerate() {
        draw_zone(panel, ticks, zone)?;
    }
    root.present()?;
    Ok(true)
}

/// One zone's panel.
fn draw_zone(
    panel: &DrawingArea<BitMapBackend<'_>, Shift>,
    ticks: &Beliefs,
    zone: usize,
) -> Result<(), Error> {
    // Each distinct belief, in order; the first is the prior.
    let mut changes: Vec<(f64, ZoneRecord)> = Vec::new();
    for (time, zones) in ticks {
        let Some(&z) = zones.get(zone) else {
            continue;
        };
        if changes
            .last()
            .is_none_or(|(_, p)| p.mean != z.mean || p.covariance != z.covariance)
        {
            changes.push((*time, z));
        }
    }
    let Some(&(_, prior)) = changes.first() else {
        return Ok(());
    };
    let step = changes.len().div_ceil(MAX_ELLIPSES).max(1);
    let drawn: Vec<(f64, ZoneRecord)> = changes
        .iter()
        .enumerate()
        .filter(|(i, _)| i % step == 0 || *i + 1 == changes.len())
        .map(|(_, c)| *c)
        .collect();
    let shapes: Vec<Vec<(f64, f64)>> = drawn
        .iter()
        .map(|(_, z)| ellipse([z.mean.x, z.mean.y], &z.covariance, 2.0))
        .collect();
    let (mut lo, mut hi) = (
        [prior.truth.x, prior.truth.y],
        [prior.truth.x, prior.truth.y],
    );
    for p in shapes.iter().flatten() {
        lo = [lo[0].min(p.0), lo[1].min(p.1)];
        hi = [hi[0].max(p.0), hi[1].max(p.1)];
    }
    let half = ((hi[0] - lo[0]).max(hi[1] - lo[1]) / 2.0 * 1.15).max(0.1);
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let kind = if prior.comm { "jammer" } else { "sensing zone" };
    let mut chart = ChartBuilder::on(panel)
        .caption(
            {
                let updates = changes.len() - 1;
                let noun = if updates == 1 { "update" } else { "updates" };
                format!("{kind} {} · {updates} {noun}", prior.index)
            },
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(
            centre[0] - half..centre[0] + half,
            centre[1] - half..centre[1] + half,
        )?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let n = shapes.len();
    for (i, (shape, (time, _))) in shapes.into_iter().zip(&drawn).enumerate() {
        let (colour, label) = if i == 0 {
            (RGBColor(150, 150, 150), "prior".to_string())
        } else {
            let f = i as f64 / (n - 1).max(1) as f64;
            #[allow(
                clippy::cast_possible_truncation,
                reason = "a value between two u8 channel values"
            )]
            let lerp = |a: f64, b: f64| (a + (b - a) * f) as u8;
            (
                RGBColor(lerp(150.0, 10.0), lerp(190.0, 40.0), lerp(240.0, 120.0)),
                format!("t = {time:.1} s"),
            )
        };
        chart
            .draw_series(LineSeries::new(shape, colour.stroke_width(2)))?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2)));
    }
    chart
        .draw_series(std::iter::once(Cross::new(
            (prior.truth.x, prior.truth.y),
            9,
            BLACK.stroke_width(3),
        )))?
        .label("true centre")
        .legend(|(x, y)| Cross::new((x + 9, y), 6, BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()?;
    Ok(())
}
