//! What a figure draws of a run ([`PlotRun`]): the ticks drawn (every tick, or a long run's
//! decimated subset), the zones' truth, the planner variant. Built from a run's log
//! ([`PlotRun::of_log`]), from a streamed run's snapshots, or from a run folder's CSVs
//! ([`crate::report::run_folder`]).

use nalgebra::Vector2;

use crate::risk::baseline::PlannerKind;
use crate::scenario::Scenario;
use crate::session::{RunLog, TickRecord};
use crate::world::{TrueCommZone, TrueSensingZone};

/// One robot at one drawn tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotRobot {
    /// Position (m).
    pub position: Vector2<f64>,
    /// Jammed, or inside a true sensing disc (drawn ×).
    pub hit: bool,
    /// c*, its farthest neighbour within comm range (m), 0 without: a jammer's disc and
    /// keep-out for this robot are drawn at δ₂·c* (eqs. 6 and 13).
    pub c_star: f64,
}

/// One target at one drawn tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotTarget {
    /// True position (m).
    pub truth: Vector2<f64>,
    /// The planner's covariance trace (m²); NaN on a tick without answer.
    pub trace: f64,
}

/// One drawn tick.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotTick {
    /// Tick index k.
    pub tick: u32,
    /// Time k·dt (s).
    pub time: f64,
    /// Per robot.
    pub robots: Vec<PlotRobot>,
    /// Per target.
    pub targets: Vec<PlotTarget>,
}

impl From<&TickRecord> for PlotTick {
    fn from(t: &TickRecord) -> PlotTick {
        PlotTick {
            tick: t.tick,
            time: t.time,
            robots: t
                .robots
                .iter()
                .map(|r| PlotRobot {
                    position: r.position,
                    hit: r.jammed || r.attacked,
                    c_star: r.c_star,
                })
                .collect(),
            targets: t
                .targets
                .iter()
                .map(|g| PlotTarget {
                    truth: g.truth,
                    trace: g.trace,
                })
                .collect(),
        }
    }
}

/// A run as the figures see it.
#[derive(Debug, Clone)]
pub struct PlotRun<'a> {
    /// The scenario (zones' distributions, robots, targets, limits).
    pub scenario: &'a Scenario,
    /// The scenario's name as run.
    pub name: String,
    /// The planner variant (its keep-outs are drawn).
    pub planner: PlannerKind,
    /// The seed.
    pub seed: u64,
    /// The link's name (`inproc`, `pty`, …).
    pub link: String,
    /// The period (s).
    pub dt: f64,
    /// The ticks drawn, in tick order.
    pub ticks: Vec<PlotTick>,
    /// Ticks the run ran (the title's count), whatever was kept.
    pub ticks_run: usize,
    /// The sensing zones' truth.
    pub sensing: Vec<TrueSensingZone>,
    /// The jammers' truth.
    pub comm: Vec<TrueCommZone>,
}

impl<'a> PlotRun<'a> {
    /// A log that keeps every tick, of a run of `s`.
    pub fn of_log(log: &RunLog, s: &'a Scenario) -> PlotRun<'a> {
        PlotRun {
            ticks: log.ticks.iter().map(PlotTick::from).collect(),
            ticks_run: log.ticks.len(),
            ..PlotRun::head(log, s)
        }
    }

    /// The run's identity from `log`, without ticks.
    pub(crate) fn head(log: &RunLog, s: &'a Scenario) -> PlotRun<'a> {
        PlotRun {
            scenario: s,
            name: log.scenario.clone(),
            planner: log.planner,
            seed: log.seed,
            link: log.link.to_string(),
            dt: log.dt,
            ticks: Vec::new(),
            ticks_run: usize::try_from(log.ticks_run).unwrap_or(usize::MAX),
            sensing: log.world.sensing_zones.clone(),
            comm: log.world.comm_zones.clone(),
        }
    }

    /// The number of drawn ticks at or before time `t` (s), at least 1 when any is drawn.
    pub fn upto(&self, t: f64) -> usize {
        let n = self.ticks.iter().take_while(|k| k.time <= t + 1e-9).count();
        n.max(usize::from(!self.ticks.is_empty()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drawn_tick_is_as_small_as_its_docs_say() {
        // Snapshots::CAP's docs: 64 + 4·32 + 2·24 = 240 bytes for 4 robots and 2 targets.
        assert_eq!(std::mem::size_of::<PlotTick>(), 64);
        assert_eq!(std::mem::size_of::<PlotRobot>(), 32);
        assert_eq!(std::mem::size_of::<PlotTarget>(), 24);
    }
}
