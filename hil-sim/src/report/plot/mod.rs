//! The figures of a run, drawn for a paper: `trajectories` (like the paper's Fig. 2 and 3),
//! `trace` (each target's covariance trace), an experiment's snapshot grid, and an animated
//! GIF of a run ([`animate`]). Each still figure is written twice, as PNG and as SVG (plotters'
//! SVG backend), from one drawing routine (`Figure`).
//!
//! - `style`: the colour-blind-safe palette (Okabe–Ito), the line styles and the legend,
//!   drawn outside the data with samples in the styles the figure uses;
//! - `geometry`: ellipses, discs, the keep-out boundaries (eqs. 11 and 13) and the view;
//! - [`frames`]: what a figure draws of a run ([`PlotRun`]): the (decimated) ticks, the
//!   world's truth, the planner variant;
//! - `world`: the map (zones, keep-outs, paths, markers) up to a tick;
//! - [`figures`]: the still figures; [`animate`]: the GIF.
//!
//! Text is drawn with DejaVu Sans, compiled in (`assets/`, its licence beside it), so the plots
//! need no system fonts (the SVGs name `sans-serif`).

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

pub mod animate;
pub mod figures;
pub mod frames;
pub(crate) mod geometry;
pub(crate) mod style;
mod world;

pub use figures::{snapshot_grid, traces, traces_of, trajectories, trajectories_of};
pub use frames::{PlotRobot, PlotRun, PlotTarget, PlotTick};
pub(crate) use geometry::{ellipse, keep_out_points};

static FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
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

/// A figure's error (plotters' errors are generic over the backend).
pub type Error = Box<dyn std::error::Error>;

/// A figure that draws on any plotters backend: [`save`] writes it as PNG and SVG.
pub(crate) trait Figure {
    /// Its size in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws it on `root` (already white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), Error>
    where
        DB::ErrorType: 'static;
}

/// Writes `fig` to `png` and beside it to the same name with extension `.svg`.
pub(crate) fn save(png: &Path, fig: &impl Figure) -> Result<(), Error> {
    register_font();
    let size = fig.size();
    {
        let root = BitMapBackend::new(png, size).into_drawing_area();
        root.fill(&WHITE)?;
        fig.draw(&root)?;
        root.present()?;
    }
    let svg = png.with_extension("svg");
    let root = SVGBackend::new(&svg, size).into_drawing_area();
    root.fill(&WHITE)?;
    fig.draw(&root)?;
    root.present()?;
    Ok(())
}
