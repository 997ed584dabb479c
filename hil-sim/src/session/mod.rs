//! The session with the planner and the run loop: set-up, then one exchange per tick.
//!
//! Session (protocol/SPEC.md §5, [`setup`]): Hello → HelloAck (retried, so a planner that is
//! still starting is waited for); ConfigBegin + ConfigChunks → ConfigAck (a Nack{InvalidConfig}
//! ends the run). Then [`run`] is a loop of six steps per tick (the methods of
//! `tick::Session`):
//! 1. `observe`: [`World::observe`], the attacks and measurements at the robots' positions;
//! 2. `tick_input`: the wire TickInput (header seq = the tick's sequence number); the host's
//!    EKF mirror (`mirror`) estimates on it as the planner will;
//! 3. `exchange`: the TickInput out, its TickOutput back within the timeout ([`exchange`]);
//! 4. `apply`: the commands, or the [`failsafe`]; a jammed robot loses its command;
//! 5. `advance`: [`World::advance`], the robots apply what they received, the targets move;
//! 6. `record`: the tick's records and exchange into the [`RunLog`].
//!
//! With [`RunOptions::realtime`] each tick first waits for its slot on a drift-free schedule
//! at dt ([`pace`]), and its answer is due before the next slot: a later one is a deadline miss,
//! handled as no answer (summary.json `pacing`).
//!
//! Faults, as a robot would see them:
//! - a jammed robot loses its command: it applies its failsafe (the world's robot: it stops, or
//!   under `limits.failsafe = "retreat"` moves away from the zones; [`planner::retreat`]),
//!   logged as [`EventKind::JammedFailsafe`];
//! - no TickOutput within the timeout (or a Nack): every robot applies its failsafe for the
//!   tick, logged and
//!   counted; after `max_consecutive_timeouts` such ticks in a row (0: never) the run ends
//!   with an error. A command is valid only for the tick whose TickInput it answers, so a robot
//!   never applies an old command: it stops on the first tick without one and resumes on the
//!   next valid one ([`EventKind::FailsafeResumed`]);
//! - a reply that answers an older tick (its seq is not the tick's) is dropped and counted;
//! - [`RESYNC_AFTER`] ticks in a row refused by the planner (Nacks) set the session up again,
//!   Hello and the Config ([`EventKind::SessionResync`], summary.json `session_resyncs`): a
//!   planner that one frame locked out (a far-future seq or time) serves again;
//! - the link closing (the planner process died, the device vanished) ends the run at once,
//!   unless the link can restart the planner ([`Link::restart`], a spawned planner process) and
//!   `max_planner_restarts` allows it: then the planner is started afresh, Hello and the Config
//!   are sent again, the tick is a failsafe tick for every robot
//!   ([`EventKind::PlannerRestartFailsafe`]) and the run goes on; the host's EKF mirror starts
//!   afresh with it.
//!
//! Estimates: `targets.csv` takes the trace from the planner's telemetry and the estimate from
//! the host's mirror (`mirror`), which runs the planner's own estimator
//! ([`planner::estimate::Estimator`]) on what the planner received.
//!
//! [`World::observe`]: crate::world::World::observe
//! [`World::advance`]: crate::world::World::advance

/// Ticks in a row refused by the planner after which the host sets the session up again.
pub const RESYNC_AFTER: u32 = 3;

pub mod exchange;
pub mod failsafe;
pub mod features;
mod log;
mod mirror;
pub mod pace;
pub mod setup;
pub mod stuck;
mod tick;

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

pub use exchange::tick_input;
pub use log::{
    Answer, Event, EventKind, Exchange, KeepAll, Observer, RobotRecord, RunLog, RunStart,
    TargetRecord, TickRecord, ZoneRecord,
};

use crate::link::{Link, LinkError};
use crate::risk::baseline::PlannerKind;
use crate::scenario::Scenario;
use tick::Session;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Ticks to run.
    pub ticks: u32,
    /// The seed (world truth, noise, priors).
    pub seed: u64,
    /// How long to wait for each answer.
    pub timeout: Duration,
    /// Ticks in a row without an answer after which the run ends with an error; 0: never.
    pub max_consecutive_timeouts: u32,
    /// Hello attempts before giving up (each waits `timeout`).
    pub hello_attempts: u32,
    /// The solver tolerance sent in the Config when the scenario sets none; `None` (the
    /// default): none, so that the planner applies its own scalar type's default (1e-8 in f64,
    /// 1e-6 in f32).
    pub tolerance: Option<f64>,
    /// How often a planner whose link closed may be restarted before the run ends with an error.
    pub max_planner_restarts: u32,
    /// The planner variant: the paper's, or a baseline ([`PlannerKind`]).
    pub planner: PlannerKind,
    /// Pace the ticks at dt, each answer due before the next tick ([`pace`], `--realtime`);
    /// otherwise the next tick goes as soon as the answer is in.
    pub realtime: bool,
    /// Run a Config that asks for a feature the planner's build lacks (its HelloAck's
    /// `features`), with each such field set to what the planner plans without it and recorded
    /// (`summary.json` `planned_without`); otherwise such a run is refused
    /// ([`RunError::MissingFeature`], [`features`]). `--allow-missing-features`.
    pub allow_missing_features: bool,
}

impl RunOptions {
    /// The scenario's ticks and seed, a 1 s timeout, 3 timeouts in a row, 5 Hello attempts, the
    /// planner's own tolerance, no planner restarts, the risk-aware planner, not paced.
    pub fn for_scenario(s: &Scenario) -> RunOptions {
        RunOptions {
            ticks: s.ticks,
            seed: s.seed,
            timeout: Duration::from_secs(1),
            max_consecutive_timeouts: 3,
            hello_attempts: 5,
            tolerance: None,
            max_planner_restarts: 0,
            planner: PlannerKind::RiskAware,
            realtime: false,
            allow_missing_features: false,
        }
    }
}

/// Why a run stopped early.
#[derive(Debug)]
pub enum RunError {
    /// Hello went unanswered or was refused.
    Handshake(String),
    /// The planner refused the Config.
    ConfigRefused(String),
    /// The Config asks for a feature the planner's build lacks (the first such field;
    /// [`features`]), and the run did not allow it ([`RunOptions::allow_missing_features`]).
    MissingFeature(features::Missing),
    /// The link failed at a tick.
    Link {
        /// The tick.
        tick: u32,
        /// What failed.
        error: LinkError,
        /// What is known about the peer.
        peer: Option<String>,
    },
    /// Too many ticks in a row without an answer.
    NoAnswer {
        /// The tick of the last timeout.
        tick: u32,
        /// How many in a row.
        count: u32,
        /// The timeout per tick.
        timeout: Duration,
        /// What is known about the peer.
        peer: Option<String>,
    },
    /// The run's observer failed (e.g. an output file could not be written).
    Output(String),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Handshake(why) => write!(f, "session: {why}"),
            RunError::ConfigRefused(why) => write!(f, "the planner refused the config: {why}"),
            RunError::MissingFeature(m) => write!(
                f,
                "the config's `{} = \"{}\"` needs the planner feature `{}`, which the \
                 planner's build lacks (its HelloAck): it would plan as `{} = \"{}\"`. Use a \
                 planner built with it, or pass --allow-missing-features to run so (recorded \
                 in summary.json, `planned_without`)",
                m.field, m.asked, m.feature, m.field, m.planned
            ),
            RunError::Link { tick, error, peer } => {
                write!(f, "tick {tick}: {error}")?;
                peer.iter().try_for_each(|p| write!(f, "; {p}"))
            }
            RunError::NoAnswer {
                tick,
                count,
                timeout,
                peer,
            } => {
                write!(
                    f,
                    "tick {tick}: no answer from the planner for {count} ticks in a row \
                     (timeout {} ms each)",
                    timeout.as_millis()
                )?;
                peer.iter().try_for_each(|p| write!(f, "; {p}"))
            }
            RunError::Output(why) => write!(f, "writing the run's outputs: {why}"),
        }
    }
}

impl std::error::Error for RunError {}

/// Runs a scenario over a link (module docs: the six steps of a tick) and keeps every tick in
/// the returned log. `progress` is called after each tick with the ticks done.
pub fn run(
    s: &Scenario,
    link: &mut dyn Link,
    opts: &RunOptions,
    progress: &mut dyn FnMut(u32),
) -> Result<RunLog, RunError> {
    let mut keep = KeepAll::default();
    let (mut log, failed) = run_observed(s, link, opts, progress, &mut keep, None)?;
    if let Some(e) = failed {
        return Err(e);
    }
    log.ticks = keep.ticks;
    log.exchanges = keep.exchanges;
    log.events = keep.events;
    Ok(log)
}

/// Runs a scenario over a link and hands each tick to `observer` as soon as it is done,
/// keeping nothing per tick: memory stays flat whatever the number of ticks.
///
/// A `stop` flag set (e.g. by Ctrl-C) ends the run at the next tick boundary, with the log's
/// `interrupted` set. `Err`: the run never started (the set-up failed, or the observer's
/// `start`). `Ok((log, Some(error)))`: it started and an error ended it after `log.ticks_run`
/// ticks, each of which the observer saw; `Ok((log, None))`: it ran to the end or was stopped.
pub fn run_observed(
    s: &Scenario,
    link: &mut dyn Link,
    opts: &RunOptions,
    progress: &mut dyn FnMut(u32),
    observer: &mut dyn Observer,
    stop: Option<&AtomicBool>,
) -> Result<(RunLog, Option<RunError>), RunError> {
    let mut session = Session::open(s, link, opts)?;
    observer
        .start(&session.start(link))
        .map_err(RunError::Output)?;
    let started = Instant::now();
    let (mut failed, mut interrupted) = (None, false);
    for _ in 0..opts.ticks {
        if stop.is_some_and(|f| f.load(Ordering::SeqCst)) {
            interrupted = true;
            break;
        }
        match one_tick(&mut session, link, observer) {
            Ok(done) => progress(done),
            Err(e) => {
                failed = Some(e);
                break;
            }
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    Ok((session.finish(link, wall_s, interrupted), failed))
}

/// One tick's six steps; the ticks done after it.
fn one_tick(
    session: &mut Session<'_>,
    link: &mut dyn Link,
    observer: &mut dyn Observer,
) -> Result<u32, RunError> {
    let slot = session.pace();
    let seen = session.observe();
    let sent = session.tick_input(&seen);
    let exchanged = session.exchange(link, &seen, &sent, slot)?;
    let commands = session.apply(link, &seen, &exchanged)?;
    session.resync(link, &seen, &exchanged)?;
    let applied = session.advance(&commands);
    let done = seen.obs.tick + 1;
    session.record(seen, sent, exchanged, commands, applied, observer)?;
    Ok(done)
}

#[cfg(test)]
#[allow(
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    reason = "the mirror replays the planner bit for bit; the f32 rounding is the wire's"
)]
mod tests {
    use super::mirror::Mirror;
    use super::*;
    use crate::link::inproc::InProcLink;
    use crate::link::{LinkKind, LinkStats};
    use crate::scenario::DEFAULT_SCENARIO;
    use crate::world::World;
    use planner::wire;
    use protocol::{Header, Message, Status};

    /// fig3 in the paper's formulation, whose ticks are all Solved.
    fn fig3() -> Scenario {
        let mut s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        s.mission.formulation = crate::mission::Formulation::Paper;
        s
    }

    fn opts(s: &Scenario, ticks: u32) -> RunOptions {
        RunOptions {
            ticks,
            timeout: Duration::from_millis(20),
            ..RunOptions::for_scenario(s)
        }
    }

    #[test]
    fn the_host_mirror_has_the_f64_planners_traces() {
        let s = fig3();
        let log = run(
            &s,
            &mut InProcLink::<f64>::new(),
            &opts(&s, 60),
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(log.ticks.len(), 60);
        for t in &log.ticks {
            assert_eq!(t.answer, Answer::Planned(Status::Solved), "tick {}", t.tick);
            for g in &t.targets {
                // The telemetry trace is the f64 planner's, rounded to f32.
                assert!(g.estimate.iter().all(|v| v.is_finite()));
                assert!(g.trace > 0.0);
            }
        }
        let mut mirror = Mirror::new(
            wire::parse_config(
                &wire::emit_config(
                    &s.config_with_prior_means(Some(&World::new(&s, s.seed).prior_means))
                        .unwrap(),
                )
                .unwrap(),
            )
            .unwrap(),
        );
        // Replaying the first tick by hand gives the logged estimate.
        let mut w = World::new(&s, s.seed);
        let obs = w.observe();
        mirror.update(3 + 1, &tick_input(&obs, 100));
        let f = &mirror.filters()[0];
        assert_eq!(f.position(), log.ticks[0].targets[0].estimate);
        let trace = f.position_trace() as f32;
        assert_eq!(trace, log.ticks[0].targets[0].trace as f32);
    }

    /// Answers the session, then goes silent.
    struct SilentAfterConfig {
        inner: InProcLink<f64>,
        configured: bool,
    }

    impl Link for SilentAfterConfig {
        fn kind(&self) -> LinkKind {
            LinkKind::Inproc
        }
        fn send(&mut self, seq: u32, msg: &Message) -> Result<(), LinkError> {
            if matches!(msg, Message::TickInput(_)) {
                self.configured = true;
                return Ok(());
            }
            self.inner.send(seq, msg)
        }
        fn recv(&mut self, t: Duration) -> Result<(Header, Message), LinkError> {
            if self.configured {
                std::thread::sleep(t);
                return Err(LinkError::Timeout);
            }
            self.inner.recv(t)
        }
        fn stats(&self) -> LinkStats {
            self.inner.stats()
        }
    }

    #[test]
    fn a_silent_planner_ends_the_run_after_the_allowed_timeouts() {
        let s = fig3();
        let mut link = SilentAfterConfig {
            inner: InProcLink::new(),
            configured: false,
        };
        let o = opts(&s, 50);
        let started = Instant::now();
        let e = run(&s, &mut link, &o, &mut |_| {}).unwrap_err();
        assert!(started.elapsed() < Duration::from_secs(2));
        match &e {
            RunError::NoAnswer { tick, count, .. } => {
                assert_eq!((*tick, *count), (2, 3));
            }
            other => panic!("{other}"),
        }
        assert!(e
            .to_string()
            .contains("no answer from the planner for 3 ticks"));
    }

    /// The in-process planner, announcing a build without any optional feature (as the MCU
    /// images were built before the zone belief fitted).
    struct WithoutFeatures {
        inner: InProcLink<f64>,
    }

    impl Link for WithoutFeatures {
        fn kind(&self) -> LinkKind {
            LinkKind::Inproc
        }
        fn send(&mut self, seq: u32, msg: &Message) -> Result<(), LinkError> {
            self.inner.send(seq, msg)
        }
        fn recv(&mut self, t: Duration) -> Result<(Header, Message), LinkError> {
            let (h, m) = self.inner.recv(t)?;
            Ok(match m {
                Message::HelloAck(a) => (
                    h,
                    Message::HelloAck(protocol::HelloAck {
                        features: protocol::Features::NONE,
                        ..a
                    }),
                ),
                m => (h, m),
            })
        }
        fn stats(&self) -> LinkStats {
            self.inner.stats()
        }
    }

    /// The shipped default (flyable fig3): `belief = "posterior"`.
    fn flyable_fig3() -> Scenario {
        let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        let c = s.config_with_prior_means(None).unwrap();
        assert_eq!(c.belief, planner::model::BeliefMode::Posterior);
        s
    }

    #[test]
    fn a_config_the_planners_build_cannot_plan_is_refused_naming_the_field() {
        let s = flyable_fig3();
        let mut link = WithoutFeatures {
            inner: InProcLink::new(),
        };
        let e = run(&s, &mut link, &opts(&s, 5), &mut |_| {}).unwrap_err();
        match &e {
            RunError::MissingFeature(m) => {
                assert_eq!(
                    (m.field, m.asked, m.planned),
                    ("belief", "posterior", "prior")
                );
            }
            other => panic!("{other}"),
        }
        assert!(e.to_string().contains("`belief = \"posterior\"`"), "{e}");
        // Refused before the Config went out: the planner never planned it.
        assert!(link.inner.server().planner().is_none());
    }

    #[test]
    fn with_the_opt_in_the_config_goes_as_the_planner_plans_it_and_says_so() {
        let s = flyable_fig3();
        let mut link = WithoutFeatures {
            inner: InProcLink::new(),
        };
        let o = RunOptions {
            allow_missing_features: true,
            ..opts(&s, 5)
        };
        let log = run(&s, &mut link, &o, &mut |_| {}).unwrap();
        assert_eq!(log.ticks.len(), 5);
        assert_eq!(log.planner_features, protocol::Features::NONE);
        let fields: Vec<_> = log.planned_without.iter().map(|m| m.field).collect();
        assert_eq!(fields, ["belief"]);
        // The Config on record and the one the planner holds both plan with the prior.
        assert_eq!(log.wire_config.belief, protocol::BeliefMode::Prior);
        let held = link.inner.server().planner().unwrap().config().belief;
        assert_eq!(held, planner::model::BeliefMode::Prior);
        let summary = crate::report::output::Summary::of(&log, &s);
        let json = serde_json::to_value(&summary).unwrap();
        assert_eq!(json["planned_without"][0]["field"], "belief");
        assert_eq!(json["planner_features"]["belief"], false);
    }

    #[test]
    fn a_planner_with_every_feature_gets_the_config_as_asked() {
        let s = flyable_fig3();
        let mut link = InProcLink::<f64>::new();
        let log = run(&s, &mut link, &opts(&s, 3), &mut |_| {}).unwrap();
        assert!(log.planned_without.is_empty());
        assert_eq!(log.planner_features, protocol::Features::ALL);
        assert_eq!(log.wire_config.belief, protocol::BeliefMode::Posterior);
    }

    /// Closes at the 10th TickInput; cannot restart its planner.
    struct ClosesAtTick10 {
        inner: InProcLink<f64>,
        ticks: u32,
    }

    impl Link for ClosesAtTick10 {
        fn kind(&self) -> LinkKind {
            LinkKind::Inproc
        }
        fn send(&mut self, seq: u32, msg: &Message) -> Result<(), LinkError> {
            if matches!(msg, Message::TickInput(_)) {
                self.ticks += 1;
                if self.ticks == 10 {
                    return Err(LinkError::Closed("gone".into()));
                }
            }
            self.inner.send(seq, msg)
        }
        fn recv(&mut self, t: Duration) -> Result<(Header, Message), LinkError> {
            self.inner.recv(t)
        }
        fn stats(&self) -> LinkStats {
            self.inner.stats()
        }
    }

    #[test]
    fn a_closed_link_that_cannot_restart_its_planner_ends_the_run() {
        let s = fig3();
        let o = RunOptions {
            max_planner_restarts: 3,
            ..opts(&s, 50)
        };
        let mut link = ClosesAtTick10 {
            inner: InProcLink::new(),
            ticks: 0,
        };
        let e = run(&s, &mut link, &o, &mut |_| {}).unwrap_err();
        assert!(matches!(e, RunError::Link { tick: 9, .. }), "{e}");
        assert!(e.to_string().contains("closed: gone"), "{e}");
    }

    /// Holds the reply of one tick for `delay` (longer than dt): the planner answers late.
    struct LateOnTick {
        inner: InProcLink<f64>,
        slow_tick: u32,
        tick: Option<u32>,
        delay: Duration,
    }

    impl Link for LateOnTick {
        fn kind(&self) -> LinkKind {
            LinkKind::Inproc
        }
        fn send(&mut self, seq: u32, msg: &Message) -> Result<(), LinkError> {
            self.inner.send(seq, msg)
        }
        fn recv(&mut self, t: Duration) -> Result<(Header, Message), LinkError> {
            if self.tick == Some(self.slow_tick) && self.delay > Duration::ZERO {
                // The reply stays queued in the planner's pipe and arrives during the next tick.
                std::thread::sleep(t.min(self.delay));
                if self.delay > t {
                    self.delay = self.delay.saturating_sub(t);
                    return Err(LinkError::Timeout);
                }
                self.delay = Duration::ZERO;
            }
            self.inner.recv(t)
        }
        fn stats(&self) -> LinkStats {
            self.inner.stats()
        }
        fn begin_tick(&mut self, tick: u32) {
            self.tick = Some(tick);
        }
    }

    #[test]
    fn a_paced_tick_answered_after_its_deadline_is_a_miss_and_the_robots_stop() {
        let s = fig3();
        let dt = Duration::from_secs_f64(s.mission.dt);
        let o = RunOptions {
            realtime: true,
            // Longer than dt: the deadline, not the timeout, is what the late answer misses.
            timeout: Duration::from_secs(2),
            ..opts(&s, 8)
        };
        let mut link = LateOnTick {
            inner: InProcLink::new(),
            slow_tick: 4,
            tick: None,
            delay: dt * 3 / 2,
        };
        let log = run(&s, &mut link, &o, &mut |_| {}).unwrap();
        let pacing = log.pacing.expect("a paced run reports its pacing");
        assert_eq!((pacing.ticks, pacing.deadline_misses), (8, 1));
        assert_eq!(log.timeouts, 1);
        // The late answer came during tick 5 and was dropped as answering an older tick.
        assert_eq!(log.stale_replies, 1);
        for t in &log.ticks {
            if t.tick == 4 {
                assert_eq!(t.answer, Answer::NoReply);
                assert!(t.robots.iter().all(|r| r.applied == [0.0, 0.0]));
            } else {
                assert_eq!(t.answer, Answer::Planned(Status::Solved), "tick {}", t.tick);
            }
        }
        let stopped: Vec<usize> = log
            .events
            .iter()
            .filter(|e| e.kind == EventKind::NoReplyFailsafe)
            .inspect(|e| assert_eq!(e.tick, 4))
            .map(|e| e.robot)
            .collect();
        assert_eq!(stopped, (0..s.robots.len()).collect::<Vec<_>>());
        // Unpaced, the same late answer is waited for: no miss, and no pacing figures.
        let mut link = LateOnTick {
            inner: InProcLink::new(),
            slow_tick: 4,
            tick: None,
            delay: dt * 3 / 2,
        };
        let o = RunOptions {
            realtime: false,
            ..o
        };
        let log = run(&s, &mut link, &o, &mut |_| {}).unwrap();
        assert!(log.pacing.is_none());
        assert_eq!(log.timeouts, 0);
    }

    #[test]
    fn a_config_that_fails_validation_never_starts_the_run() {
        let mut s = fig3();
        s.mission.comm_range = f64::NAN;
        let e = run(&s, &mut InProcLink::<f64>::new(), &opts(&s, 5), &mut |_| {}).unwrap_err();
        assert!(e.to_string().contains("comm_range"), "{e}");
    }
}
