//! A run in progress and the steps of one tick, in the order [`super::run`] calls them:
//! [`Session::observe`], [`Session::tick_input`], [`Session::exchange`], [`Session::apply`],
//! [`Session::advance`], [`Session::record`].

use std::time::Instant;

use nalgebra::Vector2;
use planner::model::Config;
use planner::serve::Detail;
use planner::wire;
use protocol::units::mps_from_mm_s;
use protocol::{Features, TickInput};

use super::exchange::{exchange, tick_input, Reply};
use super::failsafe::{Failsafe, Outcome, Verdict};
use super::features::{self, Missing};
use super::log::{
    Answer, Event, EventKind, Exchange, Observer, RobotRecord, RunLog, RunStart, TargetRecord,
    TickRecord, ZoneRecord,
};
use super::mirror::Mirror;
use super::pace::{Pacer, Slot};
use super::setup::{handshake, send_config, Seq};
use super::stuck::StuckDetector;
use super::{RunError, RunOptions, RESYNC_AFTER};
use crate::link::{Link, LinkError};
use crate::risk::exact::{standoff_risk, DiscProbability, KnownZones};
use crate::scenario::Scenario;
use crate::world::{Observation, World};

/// What the world showed at the start of a tick.
pub(super) struct Observed {
    /// The robots' view: attacks, sensors, measurements.
    pub(super) obs: Observation,
    /// The targets' true positions (m), before they move this tick.
    pub(super) targets: Vec<Vector2<f64>>,
}

/// The tick's TickInput, as sent.
pub(super) struct Sent {
    /// Its header's sequence number.
    seq: u32,
    wire: TickInput,
    /// The robots' positions as the planner receives them (cm, in m): its neighbours are
    /// decided on these, and so is the exact risk.
    positions: Vec<Vector2<f64>>,
}

/// The planner's reply to the tick, and how long it took.
pub(super) struct Exchanged {
    reply: Reply,
    round_trip_us: u64,
}

/// The tick's commands (m/s) per robot; `None`: none, the robot stops.
pub(super) struct Commands {
    /// The planner's, before the jammed robots lose theirs: the exact risk is of these.
    planned: Vec<Option<[f64; 2]>>,
    /// The ones the robots received.
    received: Vec<Option<[f64; 2]>>,
}

/// A run in progress: the world, the session's state, and what is logged so far.
pub(super) struct Session<'a> {
    s: &'a Scenario,
    opts: &'a RunOptions,
    world: World,
    zones: KnownZones,
    quadrature: DiscProbability,
    /// The planner's optional features, as its HelloAck announced them.
    planner_features: Features,
    /// The Config's fields that asked for a feature the planner lacks, sent as what it plans
    /// instead ([`RunOptions::allow_missing_features`]).
    planned_without: Vec<Missing>,
    /// The Config as sent, and as the planner decodes it (f64).
    wire_config: protocol::Config,
    planner_config: Config<f64>,
    seq: Seq,
    dt_ms: u32,
    mirror: Mirror,
    failsafe: Failsafe,
    sensor_was_ok: Vec<bool>,
    /// The `stuck` event's detector, on the world's truth.
    stuck: StuckDetector,
    planner_restarts: u32,
    /// Ticks in a row the planner refused (Nack).
    refused_in_a_row: u32,
    session_resyncs: u32,
    stale_replies: u32,
    /// The drift-free ticker of a paced run ([`RunOptions::realtime`]).
    pacer: Option<Pacer>,
    /// Ticks recorded so far.
    ticks_run: u32,
    /// The events of the tick in progress (handed to the observer with its record).
    events: Vec<Event>,
}

/// The mission's Config for the planner variant, as sent and as the planner decodes it.
fn mission_config(
    s: &Scenario,
    opts: &RunOptions,
    world: &World,
) -> Result<(protocol::Config, Config<f64>), RunError> {
    let mut config = s
        .config_with_prior_means(Some(&world.prior_means))
        .map_err(|e| RunError::ConfigRefused(format!("scenario: {e}")))?;
    if config.solver.tolerance.is_none() {
        config.solver.tolerance = opts.tolerance;
    }
    opts.planner.planner_config(&mut config);
    let wire_config = wire::emit_config(&config)
        .map_err(|e| RunError::ConfigRefused(format!("scenario: {e}")))?;
    let planner_config = wire::parse_config::<f64>(&wire_config)
        .map_err(|e| RunError::ConfigRefused(format!("as sent: {e}")))?;
    Ok((wire_config, planner_config))
}

fn link_error(tick: u32, error: LinkError, link: &mut dyn Link) -> RunError {
    RunError::Link {
        tick,
        error,
        peer: link.peer_status(),
    }
}

impl<'a> Session<'a> {
    /// The world of the run's seed, and the session set up: Hello, then the Config.
    pub(super) fn open(
        s: &'a Scenario,
        link: &mut dyn Link,
        opts: &'a RunOptions,
    ) -> Result<Session<'a>, RunError> {
        let world = World::new(s, opts.seed);
        let (mut wire_config, mut planner_config) = mission_config(s, opts, &world)?;
        let mut seq = Seq(0);
        let planner_features = handshake(link, &mut seq, opts)?;
        // What the planner's build cannot plan is refused, or with the run's opt-in sent as
        // what it will plan instead (super::features).
        let planned_without = features::missing(&wire_config, &planner_features);
        if let (Some(first), false) = (planned_without.first(), opts.allow_missing_features) {
            return Err(RunError::MissingFeature(*first));
        }
        if !planned_without.is_empty() {
            features::degrade(&mut wire_config, &planner_features);
            planner_config = wire::parse_config::<f64>(&wire_config)
                .map_err(|e| RunError::ConfigRefused(format!("as sent: {e}")))?;
        }
        link.connected();
        send_config(link, &mut seq, &wire_config, opts)?;
        Ok(Session {
            planner_features,
            planned_without,
            s,
            opts,
            world,
            zones: KnownZones::of(s),
            quadrature: DiscProbability::default(),
            mirror: Mirror::new(planner_config.clone()),
            wire_config,
            planner_config,
            seq,
            // A whole number ≥ 1 of ms (Scenario::validate); the cast saturates beyond 49 days.
            #[allow(
                clippy::cast_possible_truncation,
                reason = "dt·1000 is a validated whole number of ms"
            )]
            dt_ms: (s.mission.dt * 1000.0).round() as u32,
            failsafe: Failsafe::new(opts.max_consecutive_timeouts),
            sensor_was_ok: vec![true; s.robots.len()],
            stuck: StuckDetector::default(),
            planner_restarts: 0,
            refused_in_a_row: 0,
            session_resyncs: 0,
            stale_replies: 0,
            pacer: opts
                .realtime
                .then(|| Pacer::new(std::time::Duration::from_secs_f64(s.mission.dt))),
            ticks_run: 0,
            events: Vec::new(),
        })
    }

    /// Step 0 of a paced run: waits for the tick's slot ([`Pacer::wait`]); `None` unpaced.
    pub(super) fn pace(&mut self) -> Option<Slot> {
        self.pacer.as_mut().map(Pacer::wait)
    }

    /// Step 1: the attacks and measurements at the robots' positions ([`World::observe`]).
    pub(super) fn observe(&mut self) -> Observed {
        let obs = self.world.observe();
        let targets = self.world.targets.iter().map(|t| t.position).collect();
        Observed { obs, targets }
    }

    /// Step 2: the observation as a wire TickInput with the tick's sequence number; the mirror
    /// estimates on it as the planner will.
    pub(super) fn tick_input(&mut self, seen: &Observed) -> Sent {
        let wire = tick_input(&seen.obs, self.dt_ms);
        let positions = wire
            .robots
            .iter()
            .map(|r| wire::parse_robot::<f64>(r).position)
            .collect();
        let seq = self.seq.next();
        self.mirror.update(seq, &wire);
        Sent {
            seq,
            wire,
            positions,
        }
    }

    /// Step 3: the TickInput out, its reply back within the timeout, and in a paced run
    /// before the next tick's slot (`slot`): a reply not in by then is a deadline miss, counted
    /// and handled as no reply. A link that closed restarts its planner if it can and the
    /// options allow; otherwise the run ends.
    pub(super) fn exchange(
        &mut self,
        link: &mut dyn Link,
        seen: &Observed,
        sent: &Sent,
        slot: Option<Slot>,
    ) -> Result<Exchanged, RunError> {
        let tick = seen.obs.tick;
        link.begin_tick(tick);
        let start = Instant::now();
        let timeout = start + self.opts.timeout;
        let deadline = slot.map_or(timeout, |s| s.deadline.min(timeout));
        let reply = match exchange(
            link,
            sent.seq,
            &sent.wire,
            deadline,
            &mut self.stale_replies,
        ) {
            Ok(reply) => reply,
            Err(e @ LinkError::Closed(_))
                if self.planner_restarts < self.opts.max_planner_restarts =>
            {
                self.restart(link, tick, e)?
            }
            Err(e) => return Err(link_error(tick, e, link)),
        };
        if let (Reply::Missed, Some(pacer)) = (&reply, self.pacer.as_mut()) {
            pacer.missed();
        }
        Ok(Exchanged {
            reply,
            round_trip_us: u64::try_from(start.elapsed().as_micros()).unwrap_or(u64::MAX),
        })
    }

    /// A fresh planner after its link closed with `closed`: the session again, the mirror
    /// afresh with it.
    fn restart(
        &mut self,
        link: &mut dyn Link,
        tick: u32,
        closed: LinkError,
    ) -> Result<Reply, RunError> {
        let why = match link.restart() {
            Ok(Some(fate)) => format!("{closed}; {fate}; restarted"),
            Ok(None) => return Err(link_error(tick, closed, link)),
            Err(again) => return Err(link_error(tick, again, link)),
        };
        let features = handshake(link, &mut self.seq, self.opts)?;
        self.check_features(&features)?;
        link.connected();
        send_config(link, &mut self.seq, &self.wire_config, self.opts)?;
        self.mirror = Mirror::new(self.planner_config.clone());
        self.planner_restarts += 1;
        Ok(Reply::Restarted(why))
    }

    /// Step 4: the planner's commands, or the failsafe ([`Failsafe`]): no robot gets a command
    /// without a TickOutput (each applies its own failsafe in [`World::advance`]), and the run
    /// ends after too many ticks in a row without an answer. Then a jammed robot loses its
    /// command.
    pub(super) fn apply(
        &mut self,
        link: &mut dyn Link,
        seen: &Observed,
        exchanged: &Exchanged,
    ) -> Result<Commands, RunError> {
        let (tick, reply) = (seen.obs.tick, &exchanged.reply);
        let mut commands = vec![None; self.s.robots.len()];
        let outcome = match reply {
            Reply::Output(_) => Outcome::Answered,
            Reply::Refused(_) => Outcome::Refused,
            Reply::Missed => Outcome::Missed,
            Reply::Restarted(_) => Outcome::Restarted,
        };
        match self.failsafe.on(outcome) {
            Verdict::GiveUp { missed } => {
                return Err(RunError::NoAnswer {
                    tick,
                    count: missed,
                    timeout: self.opts.timeout,
                    peer: link.peer_status(),
                })
            }
            Verdict::Apply { resumed_after } => {
                if let Some(stopped) = resumed_after {
                    let detail = format!("after {stopped} ticks stopped");
                    self.every_robot(tick, EventKind::FailsafeResumed, detail);
                }
                if let Some(out) = reply.output() {
                    for (c, cmd) in commands.iter_mut().zip(out.commands.iter()) {
                        *c = Some(cmd.vel_mm_s.map(|v| f64::from(mps_from_mm_s(v))));
                    }
                }
            }
            Verdict::Stop => {
                let (kind, detail) = match reply {
                    Reply::Refused(nack) => (
                        EventKind::NackFailsafe,
                        format!("{}: {}", nack.code, Detail(&nack.detail)),
                    ),
                    Reply::Restarted(why) => (EventKind::PlannerRestartFailsafe, why.clone()),
                    // A TickOutput is never stopped.
                    Reply::Missed | Reply::Output(_) => (EventKind::NoReplyFailsafe, String::new()),
                };
                self.every_robot(tick, kind, detail);
            }
        }
        let planned = commands.clone();
        self.robot_events(&seen.obs, reply.output().is_some(), &mut commands);
        Ok(Commands {
            planned,
            received: commands,
        })
    }

    /// Step 4b: after [`RESYNC_AFTER`] ticks in a row that the planner refused (a Nack: a
    /// stale sequence, no Config, a refused input), the session is set up again, Hello and the
    /// Config, which restarts the planner's sequence and time checks: one frame with a far
    /// future seq or time can no longer lock the host out for the rest of the run. The mirror
    /// restarts with the planner's filters.
    pub(super) fn resync(
        &mut self,
        link: &mut dyn Link,
        seen: &Observed,
        exchanged: &Exchanged,
    ) -> Result<(), RunError> {
        let Reply::Refused(nack) = &exchanged.reply else {
            self.refused_in_a_row = 0;
            return Ok(());
        };
        self.refused_in_a_row += 1;
        if self.refused_in_a_row < RESYNC_AFTER {
            return Ok(());
        }
        let detail = format!(
            "after {} refused ticks ({}: {})",
            self.refused_in_a_row,
            nack.code,
            Detail(&nack.detail)
        );
        let features = handshake(link, &mut self.seq, self.opts)?;
        self.check_features(&features)?;
        send_config(link, &mut self.seq, &self.wire_config, self.opts)?;
        self.mirror = Mirror::new(self.planner_config.clone());
        self.refused_in_a_row = 0;
        self.session_resyncs += 1;
        self.every_robot(seen.obs.tick, EventKind::SessionResync, detail);
        Ok(())
    }

    /// A planner set up again (restarted, or after a resync) must still plan the Config as
    /// sent: its features may not have changed to fewer.
    fn check_features(&self, features: &Features) -> Result<(), RunError> {
        match features::missing(&self.wire_config, features).first() {
            Some(m) => Err(RunError::MissingFeature(*m)),
            None => Ok(()),
        }
    }

    /// The same event for every robot.
    fn every_robot(&mut self, tick: u32, kind: EventKind, detail: String) {
        for robot in 0..self.s.robots.len() {
            self.events.push(Event {
                tick,
                robot,
                kind,
                detail: detail.clone(),
            });
        }
    }

    /// Per robot: a jammed one loses its command (logged when it had one to lose); a sensor
    /// damaged or recovered is logged.
    fn robot_events(
        &mut self,
        obs: &Observation,
        answered: bool,
        commands: &mut [Option<[f64; 2]>],
    ) {
        let tick = obs.tick;
        for (i, r) in obs.robots.iter().enumerate() {
            if r.jammed {
                if answered {
                    self.events.push(Event {
                        tick,
                        robot: i,
                        kind: EventKind::JammedFailsafe,
                        detail: String::new(),
                    });
                }
                commands[i] = None;
            }
            if r.sensor_ok != self.sensor_was_ok[i] {
                self.events.push(Event {
                    tick,
                    robot: i,
                    kind: if r.sensor_ok {
                        EventKind::SensorRecovered
                    } else {
                        EventKind::SensorDamaged
                    },
                    detail: String::new(),
                });
                self.sensor_was_ok[i] = r.sensor_ok;
            }
        }
    }

    /// Step 5: the robots apply the commands they received, the targets move
    /// ([`World::advance`]). The velocities applied.
    pub(super) fn advance(&mut self, commands: &Commands) -> Vec<[f64; 2]> {
        self.world.advance(&commands.received)
    }

    /// What the observer learns before the first tick.
    pub(super) fn start(&self, link: &dyn Link) -> RunStart<'_> {
        RunStart {
            scenario: &self.s.name,
            seed: self.opts.seed,
            link: link.kind(),
            planner: self.opts.planner,
            dt: self.s.mission.dt,
            ticks_planned: self.opts.ticks,
            world: &self.world,
            planner_features: self.planner_features,
            planned_without: &self.planned_without,
        }
    }

    /// Every zone's belief (the mirror's) beside its true centre, sensing zones first.
    fn zone_records(&self) -> Vec<ZoneRecord> {
        let b = self.mirror.belief();
        let row = |comm: bool, index: usize, g: &planner::belief::Gaussian<f64>, truth| {
            let c = g.cov;
            ZoneRecord {
                comm,
                index,
                mean: g.mean,
                covariance: [[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]],
                truth,
            }
        };
        let sensing = b.sensing.iter().zip(&self.world.sensing_zones);
        let comm = b.comm.iter().zip(&self.world.comm_zones);
        sensing
            .enumerate()
            .map(|(k, (g, t))| row(false, k, g, t.centre))
            .chain(
                comm.enumerate()
                    .map(|(k, (g, t))| row(true, k, g, t.centre)),
            )
            .collect()
    }

    /// Step 6: the tick's records: robots, targets (the mirror's estimate, the telemetry's
    /// trace), the exact risk of the planned moves, and the exchange as it went; handed to the
    /// observer with the tick's events.
    pub(super) fn record(
        &mut self,
        seen: Observed,
        sent: Sent,
        exchanged: Exchanged,
        commands: Commands,
        applied: Vec<[f64; 2]>,
        observer: &mut dyn Observer,
    ) -> Result<(), RunError> {
        let Observed { obs, targets } = seen;
        let next: Vec<Vector2<f64>> = obs
            .robots
            .iter()
            .zip(&commands.planned)
            .map(|(r, u)| r.position + Vector2::from(u.unwrap_or([0.0; 2])) * self.s.mission.dt)
            .collect();
        let mut risk = self.zones.risk(&self.quadrature, &sent.positions, &next);
        if let Some(d_s) = self.mirror.standoff_distance() {
            let targets = self.mirror.predicted_positions();
            for (r, y) in risk.iter_mut().zip(&next) {
                r.standoff = Some(standoff_risk(&self.quadrature, &targets, y, d_s));
            }
        }
        let positions: Vec<Vector2<f64>> = obs.robots.iter().map(|r| r.position).collect();
        let stuck = self.stuck.push(&positions, &targets);
        for s in &stuck {
            self.events.push(Event {
                tick: obs.tick,
                robot: s.robot,
                kind: EventKind::Stuck,
                detail: format!(
                    "{} ticks without progress, its nearest target {:.2} m farther",
                    s.ticks, s.farther_m
                ),
            });
        }
        let robots = obs
            .robots
            .iter()
            .zip(applied)
            .enumerate()
            .map(|(i, (r, applied))| RobotRecord {
                position: r.position,
                applied,
                sensor_ok: r.sensor_ok,
                attacked: r.inside_sensing,
                jammed: r.jammed,
                c_star: r.c_star,
                stuck: stuck.iter().any(|s| s.robot == i),
            })
            .collect();
        let (answer, iterations, cost, traces) = telemetry(&exchanged.reply);
        let targets = targets
            .iter()
            .zip(self.mirror.filters())
            .enumerate()
            .map(|(j, (truth, f))| TargetRecord {
                truth: *truth,
                estimate: f.position(),
                covariance: {
                    let c = f.position_cov();
                    [[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]]
                },
                trace: traces.get(j).copied().unwrap_or(f64::NAN),
            })
            .collect();
        let exchange = Exchange {
            seq: sent.seq,
            input: sent.wire,
            output: exchanged.reply.output().cloned(),
        };
        let record = TickRecord {
            tick: obs.tick,
            time: obs.time,
            robots,
            targets,
            answer,
            iterations,
            cost,
            round_trip_us: exchanged.round_trip_us,
            risk,
            zones: self.zone_records(),
        };
        self.ticks_run += 1;
        let result = observer.tick(&record, &exchange, &self.events);
        self.events.clear();
        result.map_err(RunError::Output)
    }

    /// The run's log, without its ticks (the observer had them); `wall_s`: the tick loop's
    /// wall time (s).
    pub(super) fn finish(self, link: &dyn Link, wall_s: f64, interrupted: bool) -> RunLog {
        RunLog {
            scenario: self.s.name.clone(),
            seed: self.opts.seed,
            link: link.kind(),
            planner: self.opts.planner,
            dt: self.s.mission.dt,
            world: self.world,
            ticks: Vec::new(),
            exchanges: Vec::new(),
            wire_config: self.wire_config,
            planner_features: self.planner_features,
            planned_without: self.planned_without,
            events: Vec::new(),
            link_stats: link.stats(),
            timeouts: self.failsafe.missed_total(),
            stale_replies: self.stale_replies,
            planner_restarts: self.planner_restarts,
            session_resyncs: self.session_resyncs,
            pacing: self.pacer.as_ref().map(Pacer::summary),
            wall_s,
            ticks_run: self.ticks_run,
            interrupted,
        }
    }
}

/// The answer, solver iterations, cost and traces (m²) the reply reports; none without a
/// TickOutput.
fn telemetry(reply: &Reply) -> (Answer, u16, u32, Vec<f64>) {
    match reply {
        Reply::Output(out) => {
            let t = &out.telemetry;
            let traces = t.trace.iter().map(|&v| f64::from(v)).collect();
            (Answer::Planned(t.status), t.iterations, t.cost, traces)
        }
        Reply::Refused(nack) => (Answer::Refused(nack.code), 0, 0, Vec::new()),
        Reply::Missed | Reply::Restarted(_) => (Answer::NoReply, 0, 0, Vec::new()),
    }
}
