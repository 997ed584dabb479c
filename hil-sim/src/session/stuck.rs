//! The `stuck` event (issue #13, item 4): a robot that makes no progress toward its target's
//! information while its target moves away, from the world's truth.
//!
//! A robot's information about a target falls with their distance (the sensor model's
//! `R⁻¹(d)`, eq. 4), so its progress is its distance to its nearest true target,
//! `d_i = min_j ‖x_i − t_j‖`, shrinking. Per robot, [`StuckDetector`] keeps the best (least)
//! distance since its last progress (a drop of [`PROGRESS_M`] below the best) and where the
//! robot was then. A robot is stuck, and the event is logged once, when
//!
//! - it has made no progress for [`STUCK_TICKS`] ticks,
//! - its nearest target is now [`AWAY_M`] farther than the best (the target moves away), and
//! - it has itself moved less than `AWAY_M / 2` since then (it is parked, not chasing a target
//!   that outruns it);
//!
//! it is armed again by the next progress. A jammed robot that stops while its target leaves is
//! stuck by this definition too.

use nalgebra::Vector2;

/// Ticks without progress before a robot can be stuck (3 s at dt = 0.1 s).
pub const STUCK_TICKS: u32 = 30;
/// How much farther its nearest target must be than at the robot's last progress (m).
pub const AWAY_M: f64 = 1.0;
/// A drop of the distance below its best that counts as progress (m).
pub const PROGRESS_M: f64 = 0.05;

/// One robot's state.
#[derive(Debug, Clone, Copy)]
struct Track {
    /// The least distance to the nearest target since the last progress (m).
    best: f64,
    /// Where the robot was at that progress.
    at: Vector2<f64>,
    /// Ticks since.
    since: u32,
    /// The event was logged for this spell.
    reported: bool,
}

/// Detects stuck robots tick by tick, in memory that does not grow with the run.
#[derive(Debug, Clone, Default)]
pub struct StuckDetector {
    tracks: Vec<Option<Track>>,
}

/// A robot found stuck this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stuck {
    /// The robot's index.
    pub robot: usize,
    /// Ticks since its last progress.
    pub ticks: u32,
    /// How much farther its nearest target is than at that progress (m).
    pub farther_m: f64,
}

impl StuckDetector {
    /// Takes one tick's true robot and target positions; returns the robots stuck from this
    /// tick on (each once per spell).
    pub fn push(&mut self, robots: &[Vector2<f64>], targets: &[Vector2<f64>]) -> Vec<Stuck> {
        let mut out = Vec::new();
        if targets.is_empty() {
            return out;
        }
        self.tracks.resize(robots.len(), None);
        for (i, (x, track)) in robots.iter().zip(self.tracks.iter_mut()).enumerate() {
            let d = targets
                .iter()
                .map(|t| (t - x).norm())
                .fold(f64::INFINITY, f64::min);
            match track {
                Some(t) if d >= t.best - PROGRESS_M => {
                    t.since += 1;
                    t.best = t.best.min(d);
                    let farther = d - t.best;
                    if !t.reported
                        && t.since >= STUCK_TICKS
                        && farther >= AWAY_M
                        && (x - t.at).norm() < AWAY_M / 2.0
                    {
                        t.reported = true;
                        out.push(Stuck {
                            robot: i,
                            ticks: t.since,
                            farther_m: farther,
                        });
                    }
                }
                _ => {
                    *track = Some(Track {
                        best: d,
                        at: *x,
                        since: 0,
                        reported: false,
                    });
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A robot at `robot(k)` and one target at `target(k)`, for `n` ticks: the ticks it is
    /// reported stuck on.
    fn run(
        n: u32,
        robot: impl Fn(f64) -> Vector2<f64>,
        target: impl Fn(f64) -> Vector2<f64>,
    ) -> Vec<u32> {
        let mut d = StuckDetector::default();
        (0..n)
            .filter(|&k| {
                let k = f64::from(k);
                !d.push(&[robot(k)], &[target(k)]).is_empty()
            })
            .collect()
    }

    #[test]
    fn a_parked_robot_whose_target_leaves_is_stuck_once() {
        // The target leaves at 0.1 m a tick: 1 m farther after 10 ticks, stuck after 30.
        let ticks = run(
            200,
            |_| Vector2::zeros(),
            |k| Vector2::new(1.0 + 0.1 * k, 0.0),
        );
        assert_eq!(ticks, vec![STUCK_TICKS]);
    }

    #[test]
    fn a_robot_that_keeps_its_distance_or_chases_is_not_stuck() {
        // Circling around its target at 1 m: no progress, but the target does not move away.
        let circling = run(
            300,
            |k| Vector2::new((0.1 * k).cos(), (0.1 * k).sin()) + Vector2::new(0.05 * k, 0.0),
            |k| Vector2::new(0.05 * k, 0.0),
        );
        assert!(circling.is_empty());
        // Chasing a target that outruns it: farther, but the robot moves.
        let outrun = run(
            300,
            |k| Vector2::new(0.08 * k, 0.0),
            |k| Vector2::new(1.0 + 0.1 * k, 0.0),
        );
        assert!(outrun.is_empty());
    }

    #[test]
    fn a_robot_that_makes_progress_again_is_armed_again() {
        // Parked while the target leaves (ticks 0–59), then the target comes back nearer than
        // it ever was (progress below the best 1 m: re-armed), then leaves again.
        let target = |k: f64| {
            let x = if k < 60.0 {
                1.0 + 0.1 * k
            } else if k < 122.0 {
                7.0 - 0.1 * (k - 60.0)
            } else {
                0.8 + 0.1 * (k - 122.0)
            };
            Vector2::new(x, 0.0)
        };
        let ticks = run(240, |_| Vector2::zeros(), target);
        assert_eq!(ticks.len(), 2, "{ticks:?}");
        assert_eq!(ticks[0], STUCK_TICKS);
        assert!(ticks[1] > 122, "{ticks:?}");
    }
}
