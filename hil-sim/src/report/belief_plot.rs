//! `belief.png`: one zone's belief over a run (issue #13): its 2σ ellipse each time an attack
//! moved it, light to dark, over the prior's (grey) and the true centre (×). The zone drawn is
//! the one whose belief shrank most (the trace of Σ, last over first); with none moved, zone 0
//! of the first kind there is, at its prior.

use std::path::Path;

use plotters::prelude::*;

use crate::report::plot::{ellipse, register_font};
use crate::session::{RunLog, ZoneRecord};

type Error = Box<dyn std::error::Error>;

/// Ellipses drawn at most (every k-th change beyond, the last always).
const MAX_ELLIPSES: usize = 16;

fn trace(z: &ZoneRecord) -> f64 {
    z.covariance[0][0] + z.covariance[1][1]
}

/// Writes `belief.png` for `log`; `false` (nothing written) when the run has no zone.
pub fn belief_of(path: &Path, log: &RunLog) -> Result<bool, Error> {
    let (Some(first), Some(last)) = (log.ticks.first(), log.ticks.last()) else {
        return Ok(false);
    };
    if first.zones.is_empty() {
        return Ok(false);
    }
    let zone = (0..first.zones.len())
        .min_by(|&a, &b| {
            let shrink = |k: usize| trace(&last.zones[k]) / trace(&first.zones[k]);
            shrink(a).total_cmp(&shrink(b))
        })
        .unwrap_or(0);
    // Each distinct belief, in order.
    let mut changes: Vec<(f64, ZoneRecord)> = Vec::new();
    for t in &log.ticks {
        let z = t.zones[zone];
        if changes
            .last()
            .is_none_or(|(_, p)| p.mean != z.mean || p.covariance != z.covariance)
        {
            changes.push((t.time, z));
        }
    }
    let prior = changes[0].1;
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
    register_font();
    let root = BitMapBackend::new(path, (800, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let kind = if prior.comm { "comm" } else { "sensing" };
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{} · seed {} · {kind} zone {}: 2σ belief, {} updates",
                log.scenario,
                log.seed,
                prior.index,
                changes.len() - 1
            ),
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(
            centre[0] - half..centre[0] + half,
            centre[1] - half..centre[1] + half,
        )?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let n = shapes.len();
    for (i, (shape, (time, _))) in shapes.into_iter().zip(&drawn).enumerate() {
        let style = if i == 0 {
            RGBColor(150, 150, 150).stroke_width(3)
        } else {
            let f = i as f64 / (n - 1).max(1) as f64;
            #[allow(
                clippy::cast_possible_truncation,
                reason = "a value between two u8 channel values"
            )]
            let lerp = |a: f64, b: f64| (a + (b - a) * f) as u8;
            RGBColor(lerp(150.0, 10.0), lerp(190.0, 40.0), lerp(240.0, 120.0)).stroke_width(2)
        };
        let label = if i == 0 {
            "prior".to_string()
        } else {
            format!("t = {time:.1} s")
        };
        let colour = style.color;
        chart
            .draw_series(LineSeries::new(shape, style))?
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
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()?;
    root.present()?;
    Ok(true)
}
