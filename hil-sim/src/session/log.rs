//! The run's log: every tick's records, the exchanges as they went over the link, the events,
//! and the counters. [`crate::report`] turns it into files and figures.

use nalgebra::Vector2;
use protocol::{NackCode, Status, TickInput, TickOutput};

use crate::link::{LinkKind, LinkStats};
use crate::risk::baseline::PlannerKind;
use crate::risk::exact::RobotRisk;
use crate::world::World;

/// What happened to a robot (`events.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// Jammed: command lost, the robot stopped.
    JammedFailsafe,
    /// No answer from the planner this tick: the robot stopped.
    NoReplyFailsafe,
    /// The planner refused the tick (Nack): the robot stopped.
    NackFailsafe,
    /// Entered a true sensing disc: sensor damaged.
    SensorDamaged,
    /// Sensor works again (one tick after leaving the disc).
    SensorRecovered,
    /// A valid command again after ticks stopped by the no-reply or Nack failsafe.
    FailsafeResumed,
    /// The planner's link closed; the planner was restarted and the robot stopped for the tick.
    PlannerRestartFailsafe,
    /// The planner refused [`crate::session::RESYNC_AFTER`] ticks in a row: Hello and the
    /// Config were sent again, which restarts its sequence and time checks.
    SessionResync,
    /// No progress toward its nearest target for a while, as that target moved away
    /// ([`crate::session::stuck`]).
    Stuck,
}

impl EventKind {
    /// The name in `events.csv`.
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::JammedFailsafe => "jammed_failsafe",
            EventKind::NoReplyFailsafe => "no_reply_failsafe",
            EventKind::NackFailsafe => "nack_failsafe",
            EventKind::SensorDamaged => "sensor_damaged",
            EventKind::SensorRecovered => "sensor_recovered",
            EventKind::FailsafeResumed => "failsafe_resumed",
            EventKind::PlannerRestartFailsafe => "planner_restart_failsafe",
            EventKind::SessionResync => "session_resync",
            EventKind::Stuck => "stuck",
        }
    }
}

/// One logged event.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Tick index.
    pub tick: u32,
    /// Robot index.
    pub robot: usize,
    /// What.
    pub kind: EventKind,
    /// Details (e.g. the Nack's text), may be empty.
    pub detail: String,
}

/// One robot at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotRecord {
    /// Position at the start of the tick (m), true.
    pub position: Vector2<f64>,
    /// The velocity it applied this tick (m/s), after the failsafe.
    pub applied: [f64; 2],
    /// Its sensor worked.
    pub sensor_ok: bool,
    /// Inside a true sensing disc (attacked).
    pub attacked: bool,
    /// Jammed this tick (its command and measurements lost).
    pub jammed: bool,
    /// c*, the farthest neighbour within comm range (m), 0 without.
    pub c_star: f64,
    /// Found stuck on this tick (the `stuck` event, [`crate::session::stuck`]).
    pub stuck: bool,
}

/// One target at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetRecord {
    /// True position (m).
    pub truth: Vector2<f64>,
    /// The host mirror's estimate after this tick's update (m).
    pub estimate: Vector2<f64>,
    /// The host mirror's position covariance after this tick's update (m², row-major).
    pub covariance: [[f64; 2]; 2],
    /// The planner's trace from telemetry (m²); NaN on a tick without answer.
    pub trace: f64,
}

/// How the planner answered a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Answer {
    /// A TickOutput with this status.
    Planned(Status),
    /// A Nack.
    Refused(NackCode),
    /// Nothing within the timeout.
    NoReply,
}

impl Answer {
    /// Every answer that carried a command (a TickOutput), in wire-status order.
    pub const PLANNED: [Answer; 6] = [
        Answer::Planned(Status::Solved),
        Answer::Planned(Status::IterationLimit),
        Answer::Planned(Status::Infeasible),
        Answer::Planned(Status::Stalled),
        Answer::Planned(Status::NumericalFault),
        Answer::Planned(Status::BudgetExhausted),
    ];

    /// The name in `ticks.csv` and `summary.json`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Answer::Planned(Status::Solved) => "solved",
            Answer::Planned(Status::IterationLimit) => "iteration_limit",
            Answer::Planned(Status::Infeasible) => "infeasible",
            Answer::Planned(Status::Stalled) => "stalled",
            Answer::Planned(Status::NumericalFault) => "numerical_fault",
            Answer::Planned(Status::BudgetExhausted) => "budget_exhausted",
            Answer::Refused(_) => "nack",
            Answer::NoReply => "no_reply",
        }
    }
}

/// One tick.
#[derive(Debug, Clone, PartialEq)]
pub struct TickRecord {
    /// Tick index k.
    pub tick: u32,
    /// Time k·dt (s).
    pub time: f64,
    /// Per robot.
    pub robots: Vec<RobotRecord>,
    /// Per target.
    pub targets: Vec<TargetRecord>,
    /// The planner's answer.
    pub answer: Answer,
    /// Solver iterations (0 without a TickOutput).
    pub iterations: u16,
    /// The tick's cost from telemetry (µs on the host, cycles on the MCU).
    pub cost: u32,
    /// Round trip from sending the TickInput to its answer (µs).
    pub round_trip_us: u64,
    /// Per robot: the exact risk at the position the planner's command leads to (the x_{t+1} of
    /// eqs. 7c and 7d), under the scenario's zone distributions. Without a command it is the
    /// risk of staying put. A jammed robot loses its command and stays put; its risk is still
    /// that of the planned move.
    pub risk: Vec<RobotRisk>,
    /// Per zone, sensing zones first: the planner's belief of its centre after this tick's
    /// reports (the host mirror's, `planner::belief`), and where it truly is.
    pub zones: Vec<ZoneRecord>,
}

/// One zone's belief at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneRecord {
    /// A communication zone (jammer); otherwise a sensing zone.
    pub comm: bool,
    /// Its index among the zones of its kind.
    pub index: usize,
    /// The belief's mean (m).
    pub mean: Vector2<f64>,
    /// The belief's covariance (m², row-major).
    pub covariance: [[f64; 2]; 2],
    /// The true centre (m).
    pub truth: Vector2<f64>,
}

/// One tick's exchange exactly as it went over the link: what a replay needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Exchange {
    /// The TickInput's sequence number (its header's seq).
    pub seq: u32,
    /// The TickInput sent.
    pub input: TickInput,
    /// The TickOutput received for it; `None` after a Nack or a timeout.
    pub output: Option<TickOutput>,
}

/// What an [`Observer`] learns once the session is set up, before the first tick.
#[derive(Debug, Clone, Copy)]
pub struct RunStart<'a> {
    /// The scenario's name.
    pub scenario: &'a str,
    /// The seed.
    pub seed: u64,
    /// The link it runs over.
    pub link: LinkKind,
    /// The planner variant.
    pub planner: PlannerKind,
    /// The period (s).
    pub dt: f64,
    /// The ticks the run is to go (it may stop earlier: an error, or a stop request).
    pub ticks_planned: u32,
    /// The world's truth at the start (the zones' true centres, drawn once, never move).
    pub world: &'a World,
    /// The planner's optional features, as its HelloAck announced them.
    pub planner_features: protocol::Features,
    /// The Config's fields that asked for a feature the planner lacks, sent as what it plans
    /// instead (`--allow-missing-features`; [`super::features`]); empty otherwise.
    pub planned_without: &'a [super::features::Missing],
}

/// Sees a run as it goes: [`crate::session::run_observed`] hands it every tick as soon as the
/// tick is done, so the run itself keeps nothing per tick. An error ends the run
/// ([`crate::session::RunError::Output`]).
pub trait Observer {
    /// Once, after the session set-up, before the first tick.
    fn start(&mut self, start: &RunStart<'_>) -> Result<(), String>;
    /// After each tick: its record, its exchange as it went over the link, and the events
    /// logged during the tick (in order).
    fn tick(
        &mut self,
        tick: &TickRecord,
        exchange: &Exchange,
        events: &[Event],
    ) -> Result<(), String>;
}

/// The [`Observer`] of [`crate::session::run`]: keeps every tick, exchange and event in memory.
#[derive(Debug, Default)]
pub struct KeepAll {
    /// Every tick.
    pub ticks: Vec<TickRecord>,
    /// Every exchange.
    pub exchanges: Vec<Exchange>,
    /// Every event.
    pub events: Vec<Event>,
}

impl Observer for KeepAll {
    fn start(&mut self, start: &RunStart<'_>) -> Result<(), String> {
        self.ticks.reserve(start.ticks_planned as usize);
        self.exchanges.reserve(start.ticks_planned as usize);
        Ok(())
    }
    fn tick(
        &mut self,
        tick: &TickRecord,
        exchange: &Exchange,
        events: &[Event],
    ) -> Result<(), String> {
        self.ticks.push(tick.clone());
        self.exchanges.push(exchange.clone());
        self.events.extend_from_slice(events);
        Ok(())
    }
}

/// A run: what ran, its counters, and (from [`crate::session::run`]) every tick. From
/// [`crate::session::run_observed`] `ticks`, `exchanges` and `events` are empty: its observer
/// saw them.
#[derive(Debug, Clone)]
pub struct RunLog {
    /// The scenario's name.
    pub scenario: String,
    /// The seed.
    pub seed: u64,
    /// The link it ran over.
    pub link: LinkKind,
    /// The planner variant.
    pub planner: PlannerKind,
    /// The period (s).
    pub dt: f64,
    /// The world's truth at the end (zone centres, priors).
    pub world: World,
    /// Every tick.
    pub ticks: Vec<TickRecord>,
    /// Every tick's TickInput and TickOutput as sent and received, in tick order.
    pub exchanges: Vec<Exchange>,
    /// The Config as sent (wire form).
    pub wire_config: protocol::Config,
    /// The planner's optional features, as its HelloAck announced them.
    pub planner_features: protocol::Features,
    /// The Config's fields that asked for a feature the planner lacks, sent as what it plans
    /// instead ([`super::features`]); empty unless the run allowed it.
    pub planned_without: Vec<super::features::Missing>,
    /// Events.
    pub events: Vec<Event>,
    /// The link's counters.
    pub link_stats: LinkStats,
    /// Ticks without an answer in time.
    pub timeouts: u32,
    /// Replies dropped because they answered an older frame.
    pub stale_replies: u32,
    /// Times the planner was restarted after its link closed.
    pub planner_restarts: u32,
    /// Times the session was set up again after the planner refused ticks in a row.
    pub session_resyncs: u32,
    /// How a paced run kept its rate ([`super::pace`]); `None` unpaced.
    pub pacing: Option<super::pace::PacingSummary>,
    /// Wall time of the tick loop (s), session set-up excluded.
    pub wall_s: f64,
    /// Ticks run (`ticks.len()` when the log keeps them).
    pub ticks_run: u32,
    /// The run stopped early on a stop request (Ctrl-C), at a tick boundary.
    pub interrupted: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every wire status is a planned answer with a name of its own, so `summary.json` counts
    /// each (a BudgetExhausted tick as `budget_exhausted`, next to `iteration_limit`).
    #[test]
    fn every_wire_status_is_counted_under_its_own_name() {
        let names: Vec<&str> = Answer::PLANNED.iter().map(Answer::as_str).collect();
        assert_eq!(
            names,
            [
                "solved",
                "iteration_limit",
                "infeasible",
                "stalled",
                "numerical_fault",
                "budget_exhausted"
            ]
        );
        for (code, a) in Answer::PLANNED.iter().enumerate() {
            let Answer::Planned(s) = a else {
                panic!("{a:?}")
            };
            assert_eq!(*s as usize, code, "{a:?} in wire-status order");
        }
    }
}
