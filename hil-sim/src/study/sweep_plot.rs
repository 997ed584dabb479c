//! A grid sweep's figures against its first parameter: `sweep-<figure>.png`, one line per
//! planner (and per value of the other keys), each point its mean with the 95 % interval as an
//! error bar. Numeric values go on a linear axis, or a logarithmic one when they are all
//! positive and span a factor of 10 or more; other values (strings, matrices) are categories.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::report::plot::register_font;
use crate::study::plan::{GridResult, FIGURES};

type Error = Box<dyn std::error::Error>;

use crate::report::plot::style::OKABE_ITO as PALETTE;

/// One line: its label and its points (x index, mean, half-width).
struct Line {
    label: String,
    points: Vec<(usize, f64, f64)>,
}

/// Writes every figure's plot into `out`.
pub(crate) fn figures(out: &Path, r: &GridResult) -> Result<(), Error> {
    register_font();
    let pts = &r.meta.points;
    // The first key varies slowest: the points sharing point 0's first value are the other
    // keys' combinations.
    let rest = pts.iter().take_while(|p| p[0] == pts[0][0]).count().max(1);
    let firsts: Vec<&str> = pts.iter().step_by(rest).map(|p| p[0].as_str()).collect();
    let numeric: Option<Vec<f64>> = firsts.iter().map(|v| v.parse::<f64>().ok()).collect();
    let log = numeric.as_ref().is_some_and(|x| {
        let (lo, hi) = x.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
        lo > 0.0 && hi / lo >= 10.0
    });
    let key = &r.meta.keys[0];
    for (stem, heading, figure) in FIGURES {
        let mut lines = Vec::new();
        for (b, combo) in pts.iter().take(rest).enumerate() {
            for (v, planner) in r.meta.planners.iter().enumerate() {
                let others: Vec<String> = r.meta.keys[1..]
                    .iter()
                    .zip(&combo[1..])
                    .map(|(k, v)| format!("{k} = {v}"))
                    .collect();
                let label = if others.is_empty() {
                    planner.to_string()
                } else {
                    format!("{planner}, {}", others.join(", "))
                };
                let points = (0..firsts.len())
                    .filter_map(|a| {
                        let variant = r.points.get(a * rest + b)?.variants.get(v)?;
                        let i = figure(variant);
                        i.mean.is_finite().then_some((a, i.mean, i.half_width))
                    })
                    .collect();
                lines.push(Line { label, points });
            }
        }
        let path = out.join(format!("sweep-{stem}.png"));
        draw(
            &path,
            r,
            key,
            heading,
            &firsts,
            numeric.as_deref(),
            log,
            &lines,
        )?;
    }
    Ok(())
}

/// Each line with its points and error bars, in the palette's order. `x_of(a, n)`: the x of
/// value `a` for line `n`, dodged a little sideways per line so that equal figures stay
/// visible.
fn draw_lines<X: Ranged<ValueType = f64>>(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<X, RangedCoordf64>>,
    lines: &[Line],
    x_of: &dyn Fn(usize, usize) -> f64,
) -> Result<(), Error> {
    let half = |h: f64| if h.is_finite() { h } else { 0.0 };
    for (n, l) in lines.iter().enumerate() {
        let c = PALETTE[n % PALETTE.len()];
        let x_of = |a: usize| x_of(a, n);
        let pts: Vec<(f64, f64)> = l.points.iter().map(|&(a, m, _)| (x_of(a), m)).collect();
        chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?;
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))?;
        chart.draw_series(l.points.iter().map(|&(a, m, h)| {
            ErrorBar::new_vertical(x_of(a), m - half(h), m, m + half(h), c.stroke_width(2), 8)
        }))?;
    }
    Ok(())
}

#[allow(clippy::too_many_arguments, reason = "one figure's parts, drawn once")]
fn draw(
    path: &Path,
    r: &GridResult,
    key: &str,
    heading: &str,
    firsts: &[&str],
    numeric: Option<&[f64]>,
    log: bool,
    lines: &[Line],
) -> Result<(), Error> {
    let half = |h: f64| if h.is_finite() { h } else { 0.0 };
    let (lo, hi) = lines.iter().flat_map(|l| l.points.iter()).fold(
        (f64::INFINITY, f64::NEG_INFINITY),
        |(lo, hi), &(_, m, h)| (lo.min(m - half(h)), hi.max(m + half(h))),
    );
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let pad = ((hi - lo) * 0.08).max(1e-9);
    let y = (lo - pad)..(hi + pad);
    let root = BitMapBackend::new(path, (1150, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let (plot_area, legend_area) = root.split_horizontally(720);
    let caption = format!(
        "{} · {heading} against {key} · mean ± 95 % CI over {} seeds",
        r.meta.scenario, r.meta.runs
    );
    root.titled(&caption, ("sans-serif", 20))?;
    // Line n's offset from the middle line, in units of a dodge step.
    let offset = |n: usize| n as f64 - (lines.len() as f64 - 1.0) / 2.0;
    let mut builder = ChartBuilder::on(&plot_area);
    builder
        .margin(20)
        .margin_top(40)
        .x_label_area_size(50)
        .y_label_area_size(80);
    let style = ("sans-serif", 18);
    if let (Some(x), true) = (numeric, log) {
        let (xlo, xhi) = x
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
        let mut chart = builder.build_cartesian_2d((xlo / 1.5..xhi * 1.5).log_scale(), y)?;
        let step = (xhi / xlo).powf(0.01);
        let x_of = |a: usize, n: usize| x[a] * step.powf(offset(n));
        chart
            .configure_mesh()
            .x_desc(format!("{key} (log scale)"))
            .y_desc(heading)
            .label_style(style)
            .disable_x_mesh()
            .light_line_style(TRANSPARENT)
            .draw()?;
        draw_lines(&mut chart, lines, &x_of)?;
    } else {
        let (xlo, xhi) = match numeric {
            Some(x) => {
                let (a, b) = x
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                        (a.min(v), b.max(v))
                    });
                let pad = ((b - a) * 0.08).max(1e-9);
                (a - pad, b + pad)
            }
            None => (-0.5, firsts.len() as f64 - 0.5),
        };
        let mut chart = builder.build_cartesian_2d(xlo..xhi, y)?;
        let step = (xhi - xlo) * 0.01;
        let x_of = |a: usize, n: usize| numeric.map_or(a as f64, |x| x[a]) + step * offset(n);
        let labels = |v: &f64| -> String {
            if numeric.is_some() {
                format!("{v}")
            } else {
                #[allow(
                    clippy::cast_possible_truncation,
                    clippy::cast_sign_loss,
                    reason = "a category's index, rounded"
                )]
                let i = v.round().max(0.0) as usize;
                if (v - v.round()).abs() < 1e-6 {
                    firsts.get(i).map_or(String::new(), |s| (*s).to_string())
                } else {
                    String::new()
                }
            }
        };
        chart
            .configure_mesh()
            .x_desc(key)
            .y_desc(heading)
            .label_style(style)
            .x_labels(if numeric.is_some() { 8 } else { firsts.len() })
            .x_label_formatter(&labels)
            .disable_x_mesh()
            .light_line_style(TRANSPARENT)
            .draw()?;
        draw_lines(&mut chart, lines, &x_of)?;
    }
    // The legend beside the plot, never over the data.
    for (n, l) in lines.iter().enumerate() {
        let c = PALETTE[n % PALETTE.len()];
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_possible_wrap,
            reason = "a few lines"
        )]
        let top = 70 + 30 * n as i32;
        legend_area.draw(&PathElement::new([(10, top), (40, top)], c.stroke_width(3)))?;
        legend_area.draw(&Circle::new((25, top), 4, c.filled()))?;
        legend_area.draw(&Text::new(l.label.clone(), (50, top - 9), style))?;
    }
    root.present()?;
    Ok(())
}
