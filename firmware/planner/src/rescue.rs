//! The planner's state for jammed and parked robots (issue #13, items 2 and 4): under
//! `jammed = "rescue"` a robot reported jammed is planned at its failsafe's command and its
//! neighbours are pulled in ([`Problem::fix_jammed`]; `crate::problem`, "A jammed robot");
//! under `parked = "pull"` a robot that came to rest is leashed to its nearest target
//! ([`Problem::leash`]; "A parked robot").
//!
//! The crate's feature `rescue` (default on). The MCU images build the planner without it,
//! for flash (docs/PERFORMANCE.md, "The rescue and the leash on the MCU"): such a planner
//! accepts either setting and plans every robot as any other, as `jammed = "ignore"` and
//! `parked = "stay"` do, the flyable and the paper's defaults.

use nalgebra::Vector2;

use crate::capacity::MAX_ROBOTS;
use crate::model::{Config, Jammed, Parked};
use crate::problem::{guarded_distance, Problem};
use crate::retreat::failsafe_velocity;
use crate::Real;

/// A robot reporting a speed below this has come to rest (m/s; `Parked::Pull`).
const REST_SPEED_MPS: f64 = 0.05;
/// How much farther than at rest its nearest target may go before the leash pulls (m).
const PARK_SLACK_M: f64 = 0.25;

/// Per robot, what the rescue and the leash remember from tick to tick. Reset with the Config.
#[derive(Clone, Debug)]
pub struct RescueState<F> {
    /// Under `Parked::Pull`: its distance to its nearest target's estimate when it came to
    /// rest, until it is nearer again; +∞ while it is not parked.
    rest_distance: [F; MAX_ROBOTS],
    /// How many TickInputs in a row reported it jammed (`link_ok = false`): the ticks it has
    /// gone without a command, for its failsafe (`Jammed::Rescue`).
    jammed_ticks: [u8; MAX_ROBOTS],
}

impl<F: Real> Default for RescueState<F> {
    fn default() -> Self {
        Self {
            rest_distance: [F::lit(f64::INFINITY); MAX_ROBOTS],
            jammed_ticks: [0; MAX_ROBOTS],
        }
    }
}

impl<F: Real> RescueState<F> {
    /// Applies the Config's `jammed` and `parked` policies to the tick's `problem`: `jammed`
    /// has bit i set for each robot reported jammed; `positions` and `velocities` are the
    /// robots' reported ones.
    pub fn apply(
        &mut self,
        config: &Config<F>,
        problem: &mut Problem<F>,
        positions: &[Vector2<F>],
        velocities: &[Vector2<F>],
        jammed: u32,
    ) {
        let n = positions.len().min(velocities.len());
        if config.jammed == Jammed::Rescue {
            // A robot reported jammed missed the last tick's command and will likely miss this
            // one too: it moves as its failsafe does on its next tick without a command.
            let mut fixed = [Vector2::zeros(); MAX_ROBOTS];
            for i in 0..n {
                let t = &mut self.jammed_ticks[i];
                *t = if jammed & (1 << i) != 0 {
                    t.saturating_add(1)
                } else {
                    0
                };
                if *t > 0 {
                    fixed[i] =
                        failsafe_velocity(config, &positions[i], &velocities[i], u32::from(*t) + 1);
                }
            }
            problem.fix_jammed(jammed, &fixed[..n]);
        }
        if config.parked == Parked::Pull {
            self.leash_parked(problem, &velocities[..n], jammed);
        }
    }

    /// Leashes each robot that came to rest to its nearest target's predicted estimate, at the
    /// distance it had then plus [`PARK_SLACK_M`], until it is nearer again (`crate::problem`,
    /// "A parked robot"). A robot reported jammed is left alone (it is fixed, or planned as
    /// any other).
    #[inline(never)]
    fn leash_parked(&mut self, problem: &mut Problem<F>, velocities: &[Vector2<F>], jammed: u32) {
        let (rest2, none) = (
            F::lit(REST_SPEED_MPS * REST_SPEED_MPS),
            F::lit(f64::INFINITY),
        );
        for (i, v) in velocities.iter().enumerate() {
            let x = problem.positions[i];
            let (mut mean, mut d) = (x, none);
            for t in problem.targets.iter() {
                let dt = guarded_distance(&(t.mean - x));
                if dt < d {
                    (mean, d) = (t.mean, dt);
                }
            }
            if jammed & (1 << i) != 0 {
                continue;
            }
            let r = &mut self.rest_distance[i];
            if *r < none && d < *r {
                // Nearer than when it parked: progress, the leash is let go.
                *r = none;
            } else if *r == none && v.norm_squared() < rest2 {
                *r = d;
            }
            if *r < none {
                problem.leash(i, mean, *r + F::lit(PARK_SLACK_M));
            }
        }
    }
}
