//! The run loop: the session with the planner, then one exchange per tick.
//!
//! Session (protocol/SPEC.md §5): Hello → HelloAck (retried, so a planner that is still starting
//! is waited for); ConfigBegin + ConfigChunks → ConfigAck (a Nack{InvalidConfig} ends the run);
//! then per tick [`World::observe`], one TickInput (header seq = the tick's sequence number),
//! its TickOutput within the timeout, [`World::advance`].
//!
//! Faults, as a robot would see them:
//! - a jammed robot loses its command: it stops (failsafe), logged as [`EventKind::JammedFailsafe`];
//! - no TickOutput within the timeout (or a Nack): every robot stops for the tick, logged and
//!   counted; after `max_consecutive_timeouts` such ticks in a row (0: never) the run ends
//!   with an error. A command is valid only for the tick whose TickInput it answers, so a robot
//!   never applies an old command: it stops on the first tick without one and resumes on the
//!   next valid one ([`EventKind::FailsafeResumed`]);
//! - a reply that answers an older tick (its seq is not the tick's) is dropped and counted;
//! - the link closing (the planner process died, the device vanished) ends the run at once,
//!   unless the link can restart the planner ([`Link::restart`], a spawned planner process) and
//!   `max_planner_restarts` allows it: then the planner is started afresh, Hello and the Config
//!   are sent again, the tick is a failsafe tick for every robot
//!   ([`EventKind::PlannerRestartFailsafe`]) and the run goes on; the host's EKF mirror starts
//!   afresh with it.
//!
//! Estimates: the planner reports each target's trace in its telemetry, not its estimate. The
//! host runs a mirror of the planner's EKF ([`planner::ekf::TargetFilter`], f64) on exactly what
//! the planner received (the quantised TickInput, decoded by [`planner::serve::tick_from_wire`],
//! and the Config as decoded from the wire), so its estimate is the planner's own for an f64
//! planner and agrees to f32 rounding with an f32 one. `targets.csv` takes the trace from the
//! telemetry and the estimate from the mirror.

use std::fmt;
use std::time::{Duration, Instant};

use nalgebra::Vector2;
use planner::ekf::TargetFilter;
use planner::model::Config;
use planner::serve::{config_from_wire, config_to_wire, robot_from_wire, tick_from_wire};
use protocol::units::{cm_from_m, mps_from_mm_s, range_cm_from_m};
use protocol::{
    Bearing, ConfigSplitter, Hello, Message, NackCode, RobotInput, Status, TickInput, TickOutput,
    PROTOCOL_VERSION,
};

use crate::link::{Link, LinkError, LinkKind, LinkStats};
use crate::risk::baseline::PlannerKind;
use crate::risk::exact::{DiscProbability, KnownZones, RobotRisk};
use crate::scenario::Scenario;
use crate::world::{Observation, World};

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
    /// The solver tolerance sent in the Config when the scenario sets none.
    pub default_tolerance: f64,
    /// How often a planner whose link closed may be restarted before the run ends with an error.
    pub max_planner_restarts: u32,
    /// The planner variant: the paper's, or a baseline ([`PlannerKind`]).
    pub planner: PlannerKind,
}

impl RunOptions {
    /// The scenario's ticks and seed, a 1 s timeout, 3 timeouts in a row, 5 Hello attempts, the
    /// f64 planner's tolerance, no planner restarts, the risk-aware planner.
    pub fn for_scenario(s: &Scenario) -> RunOptions {
        RunOptions {
            ticks: s.ticks,
            seed: s.seed,
            timeout: Duration::from_secs(1),
            max_consecutive_timeouts: 3,
            hello_attempts: 5,
            default_tolerance: 1e-8,
            max_planner_restarts: 0,
            planner: PlannerKind::RiskAware,
        }
    }
}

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
}

/// One target at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetRecord {
    /// True position (m).
    pub truth: Vector2<f64>,
    /// The host mirror's estimate after this tick's update (m).
    pub estimate: Vector2<f64>,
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
    /// The name in `ticks.csv` and `summary.json`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Answer::Planned(Status::Solved) => "solved",
            Answer::Planned(Status::IterationLimit) => "iteration_limit",
            Answer::Planned(Status::Infeasible) => "infeasible",
            Answer::Planned(Status::NotConfigured) => "not_configured",
            Answer::Planned(Status::InputRejected) => "input_rejected",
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

/// A finished run.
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
    /// Wall time of the tick loop (s), session set-up excluded.
    pub wall_s: f64,
}

/// Why a run stopped early.
#[derive(Debug)]
pub enum RunError {
    /// Hello went unanswered or was refused.
    Handshake(String),
    /// The planner refused the Config.
    ConfigRefused(String),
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
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Handshake(why) => write!(f, "session: {why}"),
            RunError::ConfigRefused(why) => write!(f, "the planner refused the config: {why}"),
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
        }
    }
}

impl std::error::Error for RunError {}

/// The host's frame counter: every frame the host sends takes the next number.
struct Seq(u32);

impl Seq {
    fn next(&mut self) -> u32 {
        self.0 = self.0.wrapping_add(1);
        self.0
    }
}

/// The wire TickInput of an observation (positions in cm, ranges in cm, quantised bearings).
pub fn tick_input(obs: &Observation, dt_ms: u32) -> TickInput {
    let mut t = TickInput {
        time_ms: obs.tick.saturating_mul(dt_ms),
        ..TickInput::default()
    };
    for r in &obs.robots {
        // The scenario holds at most MAX_ROBOTS robots.
        let _ = t.robots.push(RobotInput {
            pos_cm: [
                cm_from_m(r.position.x as f32),
                cm_from_m(r.position.y as f32),
            ],
            sensor_ok: r.sensor_ok,
            link_ok: r.link_ok_reported,
        });
    }
    for m in &obs.measurements {
        let _ = t.measurements.push(protocol::Measurement {
            robot: m.robot,
            target: m.target,
            range_cm: range_cm_from_m(m.range as f32),
            bearing: Bearing::from_rad(m.bearing as f32),
        });
    }
    t
}

/// The host's mirror of the planner's EKF (module docs).
struct Mirror {
    config: Config<f64>,
    filters: Vec<TargetFilter<f64>>,
    last_time: Option<f64>,
}

impl Mirror {
    fn new(config: Config<f64>) -> Mirror {
        let filters = config.targets.iter().map(TargetFilter::new).collect();
        Mirror {
            config,
            filters,
            last_time: None,
        }
    }

    /// The planner's steps 3 (predict to the input's time, apply the accepted measurements).
    fn update(&mut self, seq: u32, wire: &TickInput) {
        let input = tick_from_wire::<f64>(seq, wire);
        let (period, motion, q) = (
            self.config.dt,
            self.config.motion,
            self.config.process_noise,
        );
        if let Some(last) = self.last_time {
            for f in self.filters.iter_mut() {
                *f = f.predicted(input.time - last, period, motion, q);
            }
        }
        self.last_time = Some(input.time);
        for m in &input.measurements {
            let (ri, ti) = (usize::from(m.robot), usize::from(m.target));
            let (Some(r), Some(f)) = (input.robots.get(ri), self.filters.get_mut(ti)) else {
                continue;
            };
            if r.sensor_ok {
                f.update(&self.config.sensor, &r.position, m.range, m.bearing);
            }
        }
    }
}

/// Runs a scenario over a link. `progress` is called after each tick with the ticks done.
pub fn run(
    s: &Scenario,
    link: &mut dyn Link,
    opts: &RunOptions,
    progress: &mut dyn FnMut(u32),
) -> Result<RunLog, RunError> {
    let mut world = World::new(s, opts.seed);
    let mut config = s
        .config_with_prior_means(Some(&world.prior_means))
        .map_err(|e| RunError::ConfigRefused(format!("scenario: {e}")))?;
    if s.tolerance.is_none() {
        config.solver.tolerance = opts.default_tolerance;
    }
    opts.planner.planner_config(&mut config);
    let zones = KnownZones::of(s);
    let quadrature = DiscProbability::default();
    let wire_config = config_to_wire(&config);
    let planner_config = config_from_wire::<f64>(&wire_config)
        .map_err(|e| RunError::ConfigRefused(format!("as sent: {e}")))?;
    let mut seq = Seq(0);

    handshake(link, &mut seq, opts)?;
    link.connected();
    send_config(link, &mut seq, &wire_config, opts)?;

    let dt_ms = (s.dt * 1000.0).round() as u32;
    let n_robots = s.robots.len();
    let mut mirror = Mirror::new(planner_config.clone());
    let mut planner_restarts = 0u32;
    let mut ticks = Vec::with_capacity(opts.ticks as usize);
    let mut exchanges = Vec::with_capacity(opts.ticks as usize);
    let mut events = Vec::new();
    let (mut timeouts, mut in_a_row, mut stale_replies) = (0u32, 0u32, 0u32);
    let mut sensor_was_ok = vec![true; n_robots];
    // Ticks in a row every robot was stopped by the no-reply or Nack failsafe.
    let mut stopped_for = 0u32;
    let started = Instant::now();
    for _ in 0..opts.ticks {
        let obs = world.observe();
        let k = obs.tick;
        let wire = tick_input(&obs, dt_ms);
        // The positions as the planner receives them (cm): its neighbours are decided on these.
        let seen: Vec<Vector2<f64>> = wire
            .robots
            .iter()
            .map(|r| robot_from_wire::<f64>(r).position)
            .collect();
        let tick_seq = seq.next();
        mirror.update(tick_seq, &wire);
        link.begin_tick(k);
        let sent = Instant::now();
        let link_err = |error, link: &mut dyn Link| RunError::Link {
            tick: k,
            error,
            peer: link.peer_status(),
        };
        let mut restarted = None;
        let reply = match exchange(
            link,
            tick_seq,
            &wire,
            sent + opts.timeout,
            &mut stale_replies,
        ) {
            Ok(reply) => reply,
            Err(e @ LinkError::Closed(_)) if planner_restarts < opts.max_planner_restarts => {
                let why = match link.restart() {
                    Ok(Some(fate)) => format!("{e}; {fate}; restarted"),
                    Ok(None) => return Err(link_err(e, link)),
                    Err(again) => return Err(link_err(again, link)),
                };
                handshake(link, &mut seq, opts)?;
                link.connected();
                send_config(link, &mut seq, &wire_config, opts)?;
                mirror = Mirror::new(planner_config.clone());
                planner_restarts += 1;
                restarted = Some(why);
                None
            }
            Err(e) => return Err(link_err(e, link)),
        };
        let round_trip_us = sent.elapsed().as_micros() as u64;
        exchanges.push(Exchange {
            seq: tick_seq,
            input: wire,
            output: reply.as_ref().and_then(|r| r.as_ref().ok()).cloned(),
        });
        let mut commands: Vec<Option<[f64; 2]>> = vec![None; n_robots];
        let (answer, iterations, cost, traces) = match reply {
            Some(Ok(out)) => {
                in_a_row = 0;
                if stopped_for > 0 {
                    for robot in 0..n_robots {
                        events.push(Event {
                            tick: k,
                            robot,
                            kind: EventKind::FailsafeResumed,
                            detail: format!("after {stopped_for} ticks stopped"),
                        });
                    }
                    stopped_for = 0;
                }
                for (c, cmd) in commands.iter_mut().zip(out.commands.iter()) {
                    *c = Some(cmd.vel_mm_s.map(|v| f64::from(mps_from_mm_s(v))));
                }
                let t = out.telemetry;
                let traces: Vec<f64> = t.trace.iter().map(|&v| f64::from(v)).collect();
                (Answer::Planned(t.status), t.iterations, t.cost, traces)
            }
            Some(Err(nack)) => {
                in_a_row = 0;
                stopped_for += 1;
                for robot in 0..n_robots {
                    events.push(Event {
                        tick: k,
                        robot,
                        kind: EventKind::NackFailsafe,
                        detail: format!("{}: {}", nack.code, nack.detail),
                    });
                }
                (Answer::Refused(nack.code), 0, 0, Vec::new())
            }
            None if restarted.is_some() => {
                stopped_for += 1;
                let why = restarted.take().unwrap_or_default();
                for robot in 0..n_robots {
                    events.push(Event {
                        tick: k,
                        robot,
                        kind: EventKind::PlannerRestartFailsafe,
                        detail: why.clone(),
                    });
                }
                (Answer::NoReply, 0, 0, Vec::new())
            }
            None => {
                timeouts += 1;
                in_a_row += 1;
                stopped_for += 1;
                if opts.max_consecutive_timeouts > 0 && in_a_row >= opts.max_consecutive_timeouts {
                    return Err(RunError::NoAnswer {
                        tick: k,
                        count: in_a_row,
                        timeout: opts.timeout,
                        peer: link.peer_status(),
                    });
                }
                for robot in 0..n_robots {
                    events.push(Event {
                        tick: k,
                        robot,
                        kind: EventKind::NoReplyFailsafe,
                        detail: String::new(),
                    });
                }
                (Answer::NoReply, 0, 0, Vec::new())
            }
        };
        // The planned moves, before the jammed robots lose theirs: the exact risk is of these.
        let planned = commands.clone();
        for (i, r) in obs.robots.iter().enumerate() {
            if r.jammed {
                if matches!(answer, Answer::Planned(_)) {
                    events.push(Event {
                        tick: k,
                        robot: i,
                        kind: EventKind::JammedFailsafe,
                        detail: String::new(),
                    });
                }
                commands[i] = None;
            }
            if r.sensor_ok != sensor_was_ok[i] {
                events.push(Event {
                    tick: k,
                    robot: i,
                    kind: if r.sensor_ok {
                        EventKind::SensorRecovered
                    } else {
                        EventKind::SensorDamaged
                    },
                    detail: String::new(),
                });
                sensor_was_ok[i] = r.sensor_ok;
            }
        }
        let target_truth: Vec<_> = world.targets.iter().map(|t| t.position).collect();
        let applied = world.advance(&commands);
        let current: Vec<Vector2<f64>> = obs.robots.iter().map(|r| r.position).collect();
        let next: Vec<Vector2<f64>> = current
            .iter()
            .zip(&planned)
            .map(|(x, u)| x + Vector2::from(u.unwrap_or([0.0; 2])) * s.dt)
            .collect();
        let risk = zones.risk(&quadrature, &seen, &next);
        let robots = obs
            .robots
            .iter()
            .zip(applied)
            .map(|(r, applied)| RobotRecord {
                position: r.position,
                applied,
                sensor_ok: r.sensor_ok,
                attacked: r.inside_sensing,
                jammed: r.jammed,
                c_star: r.c_star,
            })
            .collect();
        let targets = target_truth
            .iter()
            .zip(&mirror.filters)
            .enumerate()
            .map(|(j, (truth, f))| TargetRecord {
                truth: *truth,
                estimate: f.position(),
                trace: traces.get(j).copied().unwrap_or(f64::NAN),
            })
            .collect();
        ticks.push(TickRecord {
            tick: k,
            time: obs.time,
            robots,
            targets,
            answer,
            iterations,
            cost,
            round_trip_us,
            risk,
        });
        progress(k + 1);
    }
    let wall_s = started.elapsed().as_secs_f64();
    Ok(RunLog {
        scenario: s.name.clone(),
        seed: opts.seed,
        link: link.kind(),
        planner: opts.planner,
        dt: s.dt,
        world,
        ticks,
        exchanges,
        wire_config,
        events,
        link_stats: link.stats(),
        timeouts,
        stale_replies,
        planner_restarts,
        wall_s,
    })
}

/// One tick's TickInput out and its answer back: `None` when nothing answered it in time.
/// Answers to other frames are dropped and counted in `stale`.
fn exchange(
    link: &mut dyn Link,
    tick_seq: u32,
    wire: &TickInput,
    deadline: Instant,
    stale: &mut u32,
) -> Result<Option<Result<TickOutput, protocol::Nack>>, LinkError> {
    link.send(tick_seq, &Message::TickInput(wire.clone()))?;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match link.recv(left) {
            Ok((h, _)) if h.seq != tick_seq => *stale += 1,
            Ok((_, Message::TickOutput(out))) => return Ok(Some(Ok(out))),
            Ok((_, Message::Nack(n))) => return Ok(Some(Err(n))),
            Ok(_) => *stale += 1,
            Err(LinkError::Timeout) => return Ok(None),
            Err(e) => return Err(e),
        }
    }
}

fn handshake(link: &mut dyn Link, seq: &mut Seq, opts: &RunOptions) -> Result<(), RunError> {
    for _ in 0..opts.hello_attempts.max(1) {
        let s = seq.next();
        link.send(s, &Message::Hello(Hello::default()))
            .map_err(|e| RunError::Handshake(e.to_string()))?;
        let deadline = Instant::now() + opts.timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match link.recv(left) {
                Ok((h, Message::HelloAck(ack))) if h.seq == s => {
                    if ack.protocol_version != PROTOCOL_VERSION {
                        return Err(RunError::Handshake(format!(
                            "the planner speaks protocol version {}, this host {}",
                            ack.protocol_version, PROTOCOL_VERSION
                        )));
                    }
                    return Ok(());
                }
                Ok((h, Message::Nack(n))) if h.seq == s => {
                    return Err(RunError::Handshake(format!("{}: {}", n.code, n.detail)))
                }
                // An answer to an earlier Hello, or noise from a previous session.
                Ok(_) => continue,
                Err(LinkError::Timeout) => break,
                Err(e) => {
                    let peer = link.peer_status();
                    return Err(RunError::Handshake(match peer {
                        Some(p) => format!("{e}; {p}"),
                        None => e.to_string(),
                    }));
                }
            }
        }
    }
    let peer = link.peer_status();
    Err(RunError::Handshake(format!(
        "no HelloAck after {} attempts ({} ms each){}",
        opts.hello_attempts.max(1),
        opts.timeout.as_millis(),
        peer.map(|p| format!("; {p}")).unwrap_or_default()
    )))
}

fn send_config(
    link: &mut dyn Link,
    seq: &mut Seq,
    config: &protocol::Config,
    opts: &RunOptions,
) -> Result<(), RunError> {
    let refused = |e: String| RunError::ConfigRefused(e);
    let splitter = ConfigSplitter::new(config).map_err(|e| refused(e.to_string()))?;
    link.send(seq.next(), &Message::ConfigBegin(splitter.begin()))
        .map_err(|e| refused(e.to_string()))?;
    let mut last = 0;
    for i in 0..splitter.chunk_count() {
        let chunk = splitter
            .chunk(i)
            .ok_or_else(|| refused(format!("chunk {i} missing")))?;
        last = seq.next();
        link.send(last, &Message::ConfigChunk(chunk))
            .map_err(|e| refused(e.to_string()))?;
    }
    let deadline = Instant::now() + opts.timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match link.recv(left) {
            Ok((h, Message::ConfigAck(ack))) if h.seq == last => {
                let want = splitter.begin().crc32;
                if ack.crc32 != want {
                    return Err(refused(format!(
                        "ConfigAck for CRC {:#010x}, sent {want:#010x}",
                        ack.crc32
                    )));
                }
                return Ok(());
            }
            Ok((_, Message::Nack(n))) => return Err(refused(format!("{}: {}", n.code, n.detail))),
            Ok(_) => continue,
            Err(e) => {
                let peer = link.peer_status();
                return Err(refused(match peer {
                    Some(p) => format!("{e}; {p}"),
                    None => e.to_string(),
                }));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::inproc::InProcLink;
    use crate::scenario::DEFAULT_SCENARIO;
    use protocol::Header;

    fn fig3() -> Scenario {
        Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap()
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
            config_from_wire(&config_to_wire(
                &s.config_with_prior_means(Some(&World::new(&s, s.seed).prior_means))
                    .unwrap(),
            ))
            .unwrap(),
        );
        // Replaying the first tick by hand gives the logged estimate.
        let mut w = World::new(&s, s.seed);
        let obs = w.observe();
        mirror.update(3 + 1, &tick_input(&obs, 100));
        let f = &mirror.filters[0];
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

    #[test]
    fn a_config_that_fails_validation_never_starts_the_run() {
        let mut s = fig3();
        s.comm_range = f64::NAN;
        let e = run(&s, &mut InProcLink::<f64>::new(), &opts(&s, 5), &mut |_| {}).unwrap_err();
        assert!(e.to_string().contains("comm_range"), "{e}");
    }
}
