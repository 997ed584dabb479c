//! Colours, line styles and the legend. The legend is drawn in its own area beside the data
//! (never over it), and each entry's sample is drawn with the element the figure uses for
//! that series ([`Sample`]), so a dotted line in the figure is a dotted line in the legend.

use plotters::coord::Shift;
use plotters::element::{DashedPathElement, DottedPathElement};
use plotters::prelude::*;

use super::Error;

/// The Okabe–Ito palette (colour-blind safe): blue, vermilion, bluish green, reddish purple,
/// orange, sky blue, yellow, black.
pub(crate) const OKABE_ITO: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(240, 228, 66),
    RGBColor(0, 0, 0),
];

/// Sensing zones: Okabe–Ito reddish purple (pink, as in the paper's Fig. 2).
pub(crate) const SENSING: RGBColor = OKABE_ITO[3];
/// Jammers: Okabe–Ito blue (as in the paper's Fig. 3).
pub(crate) const COMM: RGBColor = OKABE_ITO[0];
/// Targets: black.
pub(crate) const TARGET: RGBColor = OKABE_ITO[7];
/// The standoff around each target, and neutral marks: grey.
pub(crate) const GREY: RGBColor = RGBColor(120, 120, 120);
/// Axis grid lines (major only).
pub(crate) const GRID: RGBColor = RGBColor(228, 228, 228);

/// Robot colours: the Okabe–Ito colours that the zones and targets do not use (orange,
/// bluish green, vermilion, sky blue, yellow), then a dark grey; robot `i` takes colour
/// `i mod 6` and its ID is written beside its markers, so robots beyond six stay apart.
const ROBOTS: [RGBColor; 6] = [
    OKABE_ITO[4],
    OKABE_ITO[2],
    OKABE_ITO[1],
    OKABE_ITO[5],
    OKABE_ITO[6],
    RGBColor(90, 90, 90),
];

/// Robot `i`'s colour.
pub(crate) fn robot_colour(i: usize) -> RGBColor {
    ROBOTS[i % ROBOTS.len()]
}

/// Target `j`'s colour where targets are told apart by colour (`trace`): the Okabe–Ito
/// palette in order (blue, vermilion, bluish green, …); in the map every target is black and
/// labelled `T<j>`.
pub(crate) fn target_colour(j: usize) -> RGBColor {
    // Yellow (index 6) is too light for a thin line on white: skipped.
    const ORDER: [usize; 7] = [0, 1, 2, 3, 4, 5, 7];
    OKABE_ITO[ORDER[j % ORDER.len()]]
}

/// Line widths (px).
pub(crate) const ROBOT_WIDTH: u32 = 3;
/// Target paths.
pub(crate) const TARGET_WIDTH: u32 = 2;
/// Dashes of the 1σ and 2σ ellipses (px): dash, gap.
pub(crate) const DASH: (i32, i32) = (9, 6);
/// Dots of a keep-out boundary (px): spacing and dot radius.
pub(crate) const DOT: (i32, i32) = (7, 2);

/// Text sizes (px): the title, axis descriptions, tick labels, legend.
pub(crate) const TITLE: u32 = 24;
/// Axis descriptions.
pub(crate) const AXIS: u32 = 20;
/// Tick labels.
pub(crate) const TICKS: u32 = 18;
/// Legend entries.
pub(crate) const LEGEND: u32 = 17;

/// A marker's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Mark {
    /// ○ (a robot's start).
    CircleOpen,
    /// ● (a robot where it is).
    CircleFilled,
    /// □ (a target's start).
    SquareOpen,
    /// ■ (a target where it is).
    SquareFilled,
    /// ▲ (a jammer's true position).
    Triangle,
    /// + (a zone's mean).
    Plus,
    /// × (a robot jammed or in a sensing disc).
    Cross,
}

/// Draws marker `m` at `at` (any coordinate system) in `colour`, `r` px in radius.
pub(crate) fn draw_mark<DB, CT>(
    area: &DrawingArea<DB, CT>,
    at: CT::From,
    m: Mark,
    colour: RGBColor,
    r: i32,
) -> Result<(), Error>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    CT: CoordTranslate,
    CT::From: Clone + 'static,
{
    let e = EmptyElement::at(at);
    let line = colour.stroke_width(2);
    match m {
        Mark::CircleOpen => area.draw(&(e + Circle::new((0, 0), r, line)))?,
        Mark::CircleFilled => area.draw(&(e + Circle::new((0, 0), r, colour.filled())))?,
        Mark::SquareOpen => area.draw(&(e + Rectangle::new([(-r, -r), (r, r)], line)))?,
        Mark::SquareFilled => {
            area.draw(&(e + Rectangle::new([(-r, -r), (r, r)], colour.filled())))?;
        }
        Mark::Triangle => area.draw(&(e + TriangleMarker::new((0, 0), r + 2, colour.filled())))?,
        Mark::Plus => area.draw(
            &(e + PathElement::new([(-r, 0), (r, 0)], line)
                + PathElement::new([(0, -r), (0, r)], line)),
        )?,
        Mark::Cross => area.draw(
            &(e + PathElement::new([(-r, -r), (r, r)], line)
                + PathElement::new([(-r, r), (r, -r)], line)),
        )?,
    }
    Ok(())
}

/// A legend entry's sample, drawn with the figure's own element for the series.
#[derive(Debug, Clone)]
pub(crate) enum Sample {
    /// A solid line.
    Line(RGBColor, u32),
    /// A dashed line ([`DASH`]).
    Dashed(RGBColor, u32),
    /// A dotted line ([`DOT`]).
    Dotted(RGBColor),
    /// A filled area (colour, opacity).
    Fill(RGBColor, f64),
    /// Markers side by side.
    Marks(Vec<(Mark, RGBColor)>),
    /// A line with a marker on it.
    LineMark(RGBColor, u32, Mark),
    /// A heading: text only.
    Heading,
}

/// Draws a dashed polyline in `colour`, `width` px, on any coordinate system.
pub(crate) fn dashed<DB, CT>(
    area: &DrawingArea<DB, CT>,
    pts: Vec<CT::From>,
    colour: RGBColor,
    width: u32,
) -> Result<(), Error>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    CT: CoordTranslate,
    CT::From: Clone + 'static,
{
    area.draw(&DashedPathElement::new(
        pts,
        DASH.0,
        DASH.1,
        colour.stroke_width(width),
    ))?;
    Ok(())
}

/// Draws a dotted polyline in `colour` on any coordinate system.
pub(crate) fn dotted<DB, CT>(
    area: &DrawingArea<DB, CT>,
    pts: Vec<CT::From>,
    colour: RGBColor,
) -> Result<(), Error>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    CT: CoordTranslate,
    CT::From: Clone + 'static,
{
    area.draw(&DottedPathElement::new(pts, 0, DOT.0, move |c| {
        Circle::new(c, DOT.1, colour.filled())
    }))?;
    Ok(())
}

/// Height of one legend line (px).
const LINE: i32 = 26;

/// Draws `entries` (sample, text) top-down in `area`, from its top-left corner; a
/// [`Sample::Heading`] is bold-less text flush left. Returns the height used.
pub(crate) fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Sample, String)],
) -> Result<i32, Error>
where
    DB::ErrorType: 'static,
{
    let font = ("sans-serif", LEGEND).into_font();
    let (x, w) = (8, 34);
    let mut y = 14;
    for (sample, text) in entries {
        let mid = y;
        match sample {
            Sample::Heading => {
                area.draw(&Text::new(text.clone(), (x, mid - 9), font.clone()))?;
                y += LINE;
                continue;
            }
            Sample::Line(c, width) => {
                area.draw(&PathElement::new(
                    [(x, mid), (x + w, mid)],
                    c.stroke_width(*width),
                ))?;
            }
            Sample::Dashed(c, width) => dashed(area, vec![(x, mid), (x + w, mid)], *c, *width)?,
            Sample::Dotted(c) => dotted(area, vec![(x, mid), (x + w, mid)], *c)?,
            Sample::Fill(c, a) => area.draw(&Rectangle::new(
                [(x, mid - 8), (x + w, mid + 8)],
                c.mix(*a).filled(),
            ))?,
            Sample::Marks(marks) => {
                for (k, (m, c)) in (0i32..).zip(marks) {
                    draw_mark(area, (x + 6 + 16 * k, mid), *m, *c, 5)?;
                }
            }
            Sample::LineMark(c, width, m) => {
                area.draw(&PathElement::new(
                    [(x, mid), (x + w, mid)],
                    c.stroke_width(*width),
                ))?;
                draw_mark(area, (x + w / 2, mid), *m, *c, 5)?;
            }
        }
        area.draw(&Text::new(
            text.clone(),
            (x + w + 10, mid - 9),
            font.clone(),
        ))?;
        y += LINE;
    }
    Ok(y)
}

/// The legend's height for `n` entries (px).
pub(crate) fn legend_height(n: usize) -> u32 {
    14 + u32::try_from(n)
        .unwrap_or(u32::MAX / 32)
        .saturating_mul(LINE.unsigned_abs())
}
