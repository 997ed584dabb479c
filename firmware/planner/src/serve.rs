//! The planner's side of the wire: the firmware's tick loop.
//!
//! The same code runs under `host planner --port PTY` (SIL), on QEMU's emulated UART and on a
//! board's UART: [`run`] receives frames from a [`protocol::Transport`], [`Server::handle`]
//! answers each one, and every answer goes back with the request's sequence number.
//!
//! Session (protocol/SPEC.md §5):
//!
//! | request | answer |
//! |---|---|
//! | Hello | HelloAck with the capacities, or Nack{UnsupportedVersion} |
//! | ConfigBegin, ConfigChunk | nothing until the last chunk; then ConfigAck once the Config passed [`Config::validate`] and replaced the previous one, or Nack{InvalidConfig, "field: reason"} (the previous Config stays) |
//! | TickInput | TickOutput (commands + telemetry), or Nack{NotConfigured, StaleSequence, InvalidInput} |
//! | anything else | Nack{UnexpectedMessage} |
//!
//! A frame the decoder rejects (bad CRC, truncated, …) is never answered: it is counted by the
//! transport's decoder and the loop goes on, so a corrupted frame can never become a command.

use core::convert::Infallible;

use heapless::Vec;
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use protocol::describe::Describe;
use protocol::units::{m_from_cm, m_from_range_cm, mm_s_from_mps};
use protocol::{
    Capacities, Command, ConfigAck, ConfigAssembler, Header, HelloAck, Message, Nack, NackCode,
    RecvError, SendError, Telemetry, TickOutput as WireTickOutput, Transport, PROTOCOL_VERSION,
};

use crate::capacity::MAX_ROBOTS;
use crate::model::{
    check_count, CommZone, Config, ConfigError, ControlCost, Field, MotionModel, Reason,
    SensingZone, SensorModel, SolverSettings, TargetPrior, Workspace,
};
use crate::solver::Status;
use crate::tick::{MeasurementInput, Planner, RobotInput, TickError, TickInput, TickStatus};
use crate::{Kernel, Real};

/// Measures a tick's cost: CPU cycles on the MCU (SysTick), microseconds on the host.
pub trait CostClock {
    fn start(&mut self);
    fn elapsed(&mut self) -> u32;
}

/// A clock that always reads zero, for tests and for links that do not report cost.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoClock;

impl CostClock for NoClock {
    fn start(&mut self) {}
    fn elapsed(&mut self) -> u32 {
        0
    }
}

/// Counters over the server's life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ServerStats {
    /// Frames handled (decoded successfully).
    pub frames: u32,
    /// TickOutputs sent.
    pub ticks: u32,
    /// Nacks sent.
    pub nacks: u32,
    /// Configs applied.
    pub configs: u32,
}

/// The planner behind the wire.
pub struct Server<F: Real> {
    /// Until the first Config is applied (`configured`), a placeholder that is never ticked.
    planner: Planner<F>,
    configured: bool,
    assembler: ConfigAssembler,
    /// CRC of the Config transfer in progress (from its ConfigBegin), echoed by ConfigAck.
    pending_crc: u32,
    stats: ServerStats,
}

impl<F: Kernel> Default for Server<F> {
    fn default() -> Self {
        Self::new()
    }
}

/// A Nack with `detail`'s text, written without `core::fmt` (protocol::describe): on the MCU
/// the formatting machinery would cost about 3 KB of flash.
fn nack(code: NackCode, detail: &(impl Describe + ?Sized)) -> Message {
    Message::Nack(Nack::describing(code, detail))
}

impl<F: Kernel> Server<F> {
    pub fn new() -> Self {
        Self {
            // Not `expect`: its message would format the error with Debug (core::fmt on the MCU).
            planner: match Planner::new(Config::new(1, F::one(), F::one())) {
                Ok(p) => p,
                Err(_) => panic!("the placeholder config is valid"),
            },
            configured: false,
            assembler: ConfigAssembler::new(),
            pending_crc: 0,
            stats: ServerStats::default(),
        }
    }

    pub fn stats(&self) -> ServerStats {
        self.stats
    }

    /// The planner, once a Config has been applied.
    pub fn planner(&self) -> Option<&Planner<F>> {
        self.configured.then_some(&self.planner)
    }

    /// One received frame in, at most one answer out.
    pub fn handle(
        &mut self,
        header: &Header,
        msg: &Message,
        clock: &mut impl CostClock,
    ) -> Option<Message> {
        self.stats.frames += 1;
        let reply = match msg {
            Message::Hello(h) if h.protocol_version != PROTOCOL_VERSION => {
                Some(nack(NackCode::UnsupportedVersion, &h.protocol_version))
            }
            Message::Hello(_) => Some(Message::HelloAck(HelloAck {
                protocol_version: PROTOCOL_VERSION,
                capacities: Capacities::THIS,
            })),
            Message::ConfigBegin(_) | Message::ConfigChunk(_) => self.config_part(msg),
            Message::TickInput(t) => Some(self.tick(header.seq, t, clock)),
            Message::Heartbeat => None,
            _ => Some(nack(
                NackCode::UnexpectedMessage,
                "only Hello, Config, TickInput and Heartbeat",
            )),
        };
        match &reply {
            Some(Message::Nack(_)) => self.stats.nacks += 1,
            Some(Message::TickOutput(_)) => self.stats.ticks += 1,
            _ => {}
        }
        reply
    }

    // Not inlined into `handle` (nor `tick`): on the MCU every request pays `handle`'s stack
    // frame, and the Config path's temporaries (a whole Planner) must not be part of it.
    #[inline(never)]
    fn config_part(&mut self, msg: &Message) -> Option<Message> {
        if let Message::ConfigBegin(b) = msg {
            self.pending_crc = b.crc32;
        }
        match self.assembler.handle(msg) {
            Ok(None) => None,
            Err(protocol::ChunkError::Duplicate { .. }) => None,
            Err(e) => Some(nack(NackCode::BadChunk, &e)),
            Ok(Some(wire)) => {
                let applied = self.apply(&wire);
                match applied {
                    Ok(()) => {
                        self.stats.configs += 1;
                        Some(Message::ConfigAck(ConfigAck {
                            crc32: self.pending_crc,
                        }))
                    }
                    Err(e) if e.reason == Reason::OverCapacity => {
                        Some(nack(NackCode::CapacityExceeded, &e))
                    }
                    Err(e) => Some(nack(NackCode::InvalidConfig, &e)),
                }
            }
        }
    }

    /// Validates a complete wire Config and, if it is valid, replaces the planner's, in place
    /// (see `Planner::reconfigure`): the first Config turns the placeholder planner of
    /// `Server::new` into the real one. A frame of its own, so that the planner-side copy of
    /// the Config does not sit on the stack beside the assembler's.
    #[inline(never)]
    fn apply(&mut self, wire: &protocol::Config) -> Result<(), ConfigError> {
        // The Config is read where config_from_wire put it: moving it out of the Result would
        // be one more copy (≈ 1.3 KB in f32) on the Config path's stack, the firmware's peak.
        let converted = config_from_wire::<F>(wire);
        let c = match &converted {
            Ok(c) => c,
            Err(e) => return Err(*e),
        };
        self.planner.reconfigure(c)?;
        self.configured = true;
        Ok(())
    }

    #[inline(never)]
    fn tick(&mut self, seq: u32, t: &protocol::TickInput, clock: &mut impl CostClock) -> Message {
        if !self.configured {
            return nack(NackCode::NotConfigured, "send a Config first");
        }
        let planner = &mut self.planner;
        clock.start();
        let result = F::tick_wire(planner, seq, t);
        let cost = clock.elapsed();
        match result {
            Ok(out) => {
                let status = match out.status {
                    TickStatus::Planned(Status::Solved) => protocol::Status::Solved,
                    TickStatus::Planned(Status::IterationLimit) => protocol::Status::IterationLimit,
                    TickStatus::Planned(Status::Infeasible) => protocol::Status::Infeasible,
                    TickStatus::Planned(Status::Stalled) => protocol::Status::Stalled,
                    // A non-finite residual (best iterate) or a non-finite problem (stop).
                    TickStatus::Planned(Status::NumericalFault) | TickStatus::SolverFault => {
                        protocol::Status::NumericalFault
                    }
                };
                let commands: Vec<Command, { protocol::MAX_ROBOTS }> = out
                    .commands
                    .iter()
                    .map(|c| Command {
                        vel_mm_s: [
                            mm_s_from_mps(c[0].to_single()),
                            mm_s_from_mps(c[1].to_single()),
                        ],
                    })
                    .collect();
                Message::TickOutput(WireTickOutput {
                    commands,
                    telemetry: Telemetry {
                        status,
                        iterations: out.iterations,
                        objective: out.objective.to_single(),
                        trace: out.traces.iter().map(|v| v.to_single()).collect(),
                        cost,
                    },
                })
            }
            Err(e @ TickError::Stale { .. }) => nack(NackCode::StaleSequence, &e),
            Err(e) => nack(NackCode::InvalidInput, &e),
        }
    }
}

/// Why [`run`] stopped.
#[derive(Debug)]
pub enum ServeError<E> {
    Recv(RecvError<E>),
    Send(SendError<E>),
}

impl<E: core::fmt::Debug> core::fmt::Display for ServeError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ServeError::Recv(e) => write!(f, "receive: {e:?}"),
            ServeError::Send(e) => write!(f, "send: {e:?}"),
        }
    }
}

/// The tick loop: receive, answer, repeat. Returns only when the link fails or closes; a
/// frame the decoder rejects is skipped (and counted in the transport's stats).
pub fn run<T, F>(
    t: &mut Transport<T>,
    server: &mut Server<F>,
    clock: &mut impl CostClock,
) -> Result<Infallible, ServeError<T::Error>>
where
    T: embedded_io::Read + embedded_io::Write,
    F: Kernel,
{
    loop {
        // The received message is looked at where `recv` put it, not moved out: on the MCU a
        // move is a copy of ≈ 1 KB of stack.
        let received = t.recv();
        if let Ok((header, msg)) = &received {
            if let Some(reply) = server.handle(header, msg, clock) {
                t.send(header.seq, &reply).map_err(ServeError::Send)?;
            }
            continue;
        }
        match received {
            Err(RecvError::Decode(_)) | Ok(_) => continue,
            Err(e) => return Err(ServeError::Recv(e)),
        }
    }
}

/// A wire TickInput as the planner's input.
pub fn tick_from_wire<F: Real>(seq: u32, t: &protocol::TickInput) -> TickInput<F> {
    TickInput {
        seq,
        time: F::from_millis(t.time_ms),
        robots: t
            .robots
            .iter()
            .take(MAX_ROBOTS)
            .map(robot_from_wire)
            .collect(),
        measurements: t.measurements.iter().map(measurement_from_wire).collect(),
    }
}

/// [`Planner::tick_from`] on a wire TickInput: the input converted entry by entry as the
/// planner reads it (the same values as [`tick_from_wire`]), not into a [`TickInput`] first,
/// which would be 1.75 KB of stack in f32.
pub(crate) fn tick_wire<F: Kernel>(
    planner: &mut Planner<F>,
    seq: u32,
    t: &protocol::TickInput,
) -> Result<crate::tick::TickOutput<F>, TickError> {
    planner.tick_from(
        seq,
        F::from_millis(t.time_ms),
        t.robots.iter().take(MAX_ROBOTS).map(robot_from_wire),
        t.measurements.iter().map(measurement_from_wire),
    )
}

/// One robot of a wire TickInput as the planner's.
pub fn robot_from_wire<F: Real>(r: &protocol::RobotInput) -> RobotInput<F> {
    let c = F::from_single;
    RobotInput {
        position: Vector2::new(c(m_from_cm(r.pos_cm[0])), c(m_from_cm(r.pos_cm[1]))),
        sensor_ok: r.sensor_ok,
        link_ok: r.link_ok,
    }
}

/// One measurement of a wire TickInput as the planner's.
pub fn measurement_from_wire<F: Real>(m: &protocol::Measurement) -> MeasurementInput<F> {
    let c = F::from_single;
    MeasurementInput {
        robot: m.robot,
        target: m.target,
        range: c(m_from_range_cm(m.range_cm)),
        bearing: c(m.bearing.to_rad()),
    }
}

/// The wire Config as the planner's, validated.
///
/// Never inlined: on the MCU its temporaries then do not widen the Config path's frame.
#[inline(never)]
pub fn config_from_wire<F: Real>(c: &protocol::Config) -> Result<Config<F>, ConfigError> {
    let n = usize::from(c.n_robots);
    check_count(n, MAX_ROBOTS, Field::Robots)?;
    // Built directly in F (no f64 intermediate: on the MCU the Config path's stack is the peak).
    let d = F::from_single;
    let mut cfg = Config::<F>::new(n, d(c.dt_s), d(c.u_max_mps));
    cfg.workspace = c.workspace.map(|w| Workspace {
        min: Vector2::new(d(w[0]), d(w[1])),
        max: Vector2::new(d(w[2]), d(w[3])),
    });
    cfg.w_trace = d(c.w_trace);
    cfg.w_control = d(c.w_control);
    cfg.control = match c.control {
        protocol::ControlCost::Norm => ControlCost::Norm { eta: d(c.eta) },
        protocol::ControlCost::Squared => ControlCost::Squared,
    };
    cfg.sensor = SensorModel {
        range_peak: d(c.sensor.range_peak),
        range_shape: d(c.sensor.range_shape),
        bearing_peak: d(c.sensor.bearing_peak),
        bearing_shape: d(c.sensor.bearing_shape),
    };
    cfg.motion = match c.motion {
        protocol::MotionModel::ConstantVelocity => MotionModel::ConstantVelocity,
        protocol::MotionModel::RandomWalk => MotionModel::RandomWalk,
    };
    cfg.process_noise = d(c.process_noise);
    for t in &c.targets {
        let u = t.cov.map(d);
        // Upper triangle row by row: 00 01 02 03 11 12 13 22 23 33.
        let cov = Matrix4::new(
            u[0], u[1], u[2], u[3], u[1], u[4], u[5], u[6], u[2], u[5], u[7], u[8], u[3], u[6],
            u[8], u[9],
        );
        let m = t.mean.map(d);
        // The wire lists hold at most the planner's capacities.
        let _ = cfg.targets.push(TargetPrior {
            mean: Vector4::new(m[0], m[1], m[2], m[3]),
            cov,
        });
    }
    let sym2 = |c: &[f32; 3]| Matrix2::new(d(c[0]), d(c[1]), d(c[1]), d(c[2]));
    for z in &c.sensing_zones {
        let _ = cfg.sensing_zones.push(SensingZone {
            mean: Vector2::new(d(z.mean[0]), d(z.mean[1])),
            cov: sym2(&z.cov),
            radius: d(z.radius_m),
            eps: d(z.eps),
        });
    }
    for z in &c.comm_zones {
        let _ = cfg.comm_zones.push(CommZone {
            mean: Vector2::new(d(z.mean[0]), d(z.mean[1])),
            cov: sym2(&z.cov),
            delta: d(z.delta),
            eps: d(z.eps),
        });
    }
    cfg.comm_range = d(c.comm_range_m);
    cfg.min_separation = d(c.min_separation_m);
    // The wire carries f32: the f64 default tolerance (1e-8) arrives as 1e-8f32. Read that as
    // "the default", which is this planner's own (1e-6 for an f32 planner, which cannot reach
    // 1e-8; the planner also never goes below `Real::min_tolerance`).
    let default_tolerance = <f64 as Real>::default_tolerance();
    cfg.solver = SolverSettings {
        tolerance: if c.solver.tolerance == default_tolerance as f32 {
            F::default_tolerance()
        } else {
            d(c.solver.tolerance)
        },
        max_iterations: c.solver.max_iterations,
    };
    cfg.validate()?;
    Ok(cfg)
}

/// The planner's Config on the wire (f32). The inverse of [`config_from_wire`] up to f32
/// rounding.
pub fn config_to_wire(c: &Config<f64>) -> protocol::Config {
    let f = |x: f64| x as f32;
    protocol::Config {
        dt_s: f(c.dt),
        u_max_mps: f(c.u_max),
        workspace: c
            .workspace
            .map(|w| [f(w.min.x), f(w.min.y), f(w.max.x), f(w.max.y)]),
        w_trace: f(c.w_trace),
        w_control: f(c.w_control),
        control: match c.control {
            ControlCost::Norm { .. } => protocol::ControlCost::Norm,
            ControlCost::Squared => protocol::ControlCost::Squared,
        },
        eta: match c.control {
            ControlCost::Norm { eta } => f(eta),
            ControlCost::Squared => protocol::Config::DEFAULT_ETA,
        },
        sensor: protocol::SensorModel {
            range_peak: f(c.sensor.range_peak),
            range_shape: f(c.sensor.range_shape),
            bearing_peak: f(c.sensor.bearing_peak),
            bearing_shape: f(c.sensor.bearing_shape),
        },
        motion: match c.motion {
            MotionModel::ConstantVelocity => protocol::MotionModel::ConstantVelocity,
            MotionModel::RandomWalk => protocol::MotionModel::RandomWalk,
        },
        process_noise: f(c.process_noise),
        n_robots: c.n_robots.min(u8::MAX as usize) as u8,
        targets: c
            .targets
            .iter()
            .map(|t| {
                let m = &t.cov;
                protocol::TargetPrior {
                    mean: [f(t.mean[0]), f(t.mean[1]), f(t.mean[2]), f(t.mean[3])],
                    cov: [
                        f(m[(0, 0)]),
                        f(m[(0, 1)]),
                        f(m[(0, 2)]),
                        f(m[(0, 3)]),
                        f(m[(1, 1)]),
                        f(m[(1, 2)]),
                        f(m[(1, 3)]),
                        f(m[(2, 2)]),
                        f(m[(2, 3)]),
                        f(m[(3, 3)]),
                    ],
                }
            })
            .collect(),
        sensing_zones: c
            .sensing_zones
            .iter()
            .map(|z| protocol::SensingZone {
                mean: [f(z.mean.x), f(z.mean.y)],
                cov: [f(z.cov[(0, 0)]), f(z.cov[(0, 1)]), f(z.cov[(1, 1)])],
                radius_m: f(z.radius),
                eps: f(z.eps),
            })
            .collect(),
        comm_zones: c
            .comm_zones
            .iter()
            .map(|z| protocol::CommZone {
                mean: [f(z.mean.x), f(z.mean.y)],
                cov: [f(z.cov[(0, 0)]), f(z.cov[(0, 1)]), f(z.cov[(1, 1)])],
                delta: f(z.delta),
                eps: f(z.eps),
            })
            .collect(),
        comm_range_m: f(c.comm_range),
        min_separation_m: f(c.min_separation),
        solver: protocol::SolverSettings {
            max_iterations: c.solver.max_iterations,
            tolerance: f(c.solver.tolerance),
        },
    }
}
