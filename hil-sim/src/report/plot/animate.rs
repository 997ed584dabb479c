//! An animated GIF of a run (`vigil plot RUN --animate`): the map ([`super::figures`]'s) at
//! evenly spaced drawn ticks, at most [`MAX_FRAMES`] frames (a long run is decimated), the last
//! frame held.

use std::path::Path;

use plotters::prelude::*;

use super::figures::Map;
use super::frames::PlotRun;
use super::{register_font, Error, Figure};

/// Frames at most.
pub const MAX_FRAMES: usize = 120;
/// The time between frames (ms).
pub const FRAME_MS: u32 = 100;

/// The drawn-tick counts (`upto`) of the frames of a run with `n` drawn ticks: at most
/// `max` of them, evenly spaced, the last one `n`.
pub fn frame_ticks(n: usize, max: usize) -> Vec<usize> {
    if n == 0 || max == 0 {
        return Vec::new();
    }
    let frames = n.min(max);
    // Frame k shows ⌈(k+1)·n/frames⌉ ticks: increasing, the last one all n.
    (1..=frames).map(|k| (k * n).div_ceil(frames)).collect()
}

/// Writes the GIF of `run` to `path`; returns its number of frames.
pub fn gif(path: &Path, run: &PlotRun<'_>) -> Result<usize, Error> {
    register_font();
    let frames = frame_ticks(run.ticks.len(), MAX_FRAMES);
    let mut map = Map::new(run, run.ticks.len(), 640);
    let root = BitMapBackend::gif(path, map.size(), FRAME_MS)?.into_drawing_area();
    for &upto in &frames {
        map.upto = upto;
        root.fill(&WHITE)?;
        map.draw(&root)?;
        root.present()?;
    }
    Ok(frames.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_evenly_spaced_increasing_and_end_with_the_run() {
        assert_eq!(frame_ticks(5, 120), vec![1, 2, 3, 4, 5]);
        let f = frame_ticks(4097, 120);
        assert_eq!(f.len(), 120);
        assert_eq!(*f.last().unwrap(), 4097);
        assert!(f.windows(2).all(|w| w[0] < w[1]));
        let gaps: Vec<usize> = f.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(gaps.iter().all(|&g| g == 34 || g == 35), "{gaps:?}");
        assert!(frame_ticks(0, 120).is_empty());
    }
}
