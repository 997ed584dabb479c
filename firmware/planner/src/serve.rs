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
//! | Hello | HelloAck with the capacities, this build's optional features ([`FEATURES`]) and the planner's nonce ([`answer`]), or Nack{UnsupportedVersion} |
//! | ConfigBegin, ConfigChunk | nothing until the last chunk; then ConfigAck once the Config passed [`Config::validate`](crate::model::Config::validate) and replaced the previous one, or Nack{InvalidConfig, "field: reason"} (the previous Config stays) |
//! | TickInput | TickOutput (commands + telemetry), or Nack{NotConfigured, StaleSequence, InvalidInput} |
//! | Heartbeat | Heartbeat (a liveness probe; configured or not) |
//! | anything else | Nack{UnexpectedMessage} |
//!
//! A frame the decoder rejects (bad CRC, truncated, …) or that fails authentication (a forged
//! tag, a reflected frame, another session's key, a replayed counter: protocol::auth) is never
//! answered: it is counted by the transport's decoder and the loop goes on, so a corrupted or
//! forged frame can never become a command.

use core::convert::Infallible;

use heapless::Vec;
use protocol::auth::NONCE_LEN;
use protocol::describe::{Coded, Describe, Sink};
use protocol::units::mm_s_from_mps;
use protocol::{
    Capacities, Command, ConfigAck, ConfigAssembler, Features, Header, HelloAck, Message, Nack,
    NackCode, RecvError, SendError, Telemetry, TickOutput as WireTickOutput, Transport,
    PROTOCOL_VERSION,
};

use crate::capacity::gather;
use crate::model::{ConfigError, Reason};
use crate::solver::Status;
use crate::tick::{Planner, TickError, TickStatus};
use crate::wire;
use crate::{Kernel, Real};

/// The optional features this build of the planner has (its crate features `belief`, `rescue`
/// and `screening`), announced in every HelloAck: a build without one plans a Config that asks
/// for it as if it had not, and the host must not take that for the Config's planner
/// (hil-sim's session refuses it, or with an explicit opt-in records what was planned).
pub const FEATURES: Features = Features {
    belief: cfg!(feature = "belief"),
    rescue: cfg!(feature = "rescue"),
    screening: cfg!(feature = "screening"),
};

/// Measures a tick's cost: CPU cycles on the MCU (SysTick), microseconds on the host.
pub trait CostClock {
    /// Starts a measurement (at the tick's start).
    fn start(&mut self);
    /// Cost since the last [`CostClock::start`], in the clock's unit (cycles or µs).
    fn elapsed(&mut self) -> u32;
    /// Whatever varies between Hellos and between boots on this board (a free-running counter
    /// read now, a hardware RNG), mixed into the planner's session nonce
    /// (`protocol::LinkAuth::planner_nonce`, SPEC.md §4.1). The default, 0, leaves only the
    /// nonce's per-boot count: unique within a boot, repeated across boots.
    fn entropy(&mut self) -> u64 {
        0
    }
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
/// the formatting machinery costs flash (measured in docs/PERFORMANCE.md, “Firmware under QEMU”).
fn nack(code: NackCode, detail: &(impl Describe + ?Sized)) -> Message {
    Message::Nack(Nack::describing(code, detail))
}

/// A Nack for the error `e`: its text with the feature `nack-text` (every host build), its
/// code without (the MCU images: the texts of the Config, tick and chunk errors, 1.9 KB of
/// flash, stay on the host, which reads the code back with [`describe_detail`]).
fn nack_for(code: NackCode, e: &impl Coded) -> Message {
    #[cfg(feature = "nack-text")]
    return nack(code, e);
    #[cfg(not(feature = "nack-text"))]
    Message::Nack(Nack::coded(code, e))
}

/// Writes a Nack's detail as text: a coded error ([`Coded`]: a planner without `nack-text`,
/// the MCU) described from its value, any other detail as it is. What a host shows of a
/// Nack, whichever planner sent it.
pub fn describe_detail(detail: &str, out: &mut dyn Sink) {
    if let Some(e) = ConfigError::parse_code(detail) {
        e.describe(out);
    } else if let Some(e) = TickError::parse_code(detail) {
        e.describe(out);
    } else if let Some(e) = protocol::ChunkError::parse_code(detail) {
        e.describe(out);
    } else {
        out.text(detail);
    }
}

impl<F: Kernel> Server<F> {
    /// A server that has no Config yet: it answers Hello and Config transfers, and Nacks ticks.
    pub fn new() -> Self {
        Self {
            planner: Planner::placeholder(),
            configured: false,
            assembler: ConfigAssembler::new(),
            pending_crc: 0,
            stats: ServerStats::default(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> ServerStats {
        self.stats
    }

    /// Sets the board's instruction rate, from which each tick's work budget follows
    /// ([`Planner::set_instruction_rate`]).
    pub fn set_instruction_rate(&mut self, instructions_per_s: u32) {
        self.planner.set_instruction_rate(instructions_per_s);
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
            // The nonce is the transport's to make ([`answer`]): it holds the team key.
            Message::Hello(_) => Some(Message::HelloAck(HelloAck {
                protocol_version: PROTOCOL_VERSION,
                capacities: Capacities::THIS,
                features: FEATURES,
                nonce_p: [0; NONCE_LEN],
            })),
            Message::ConfigBegin(_) | Message::ConfigChunk(_) => self.config_part(msg),
            Message::TickInput(t) => Some(self.tick(header.seq, t, clock)),
            // A liveness probe: answered in kind, with the probe's seq (SPEC §5.7).
            Message::Heartbeat => Some(Message::Heartbeat),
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
            Err(e) => Some(nack_for(NackCode::BadChunk, &e)),
            Ok(Some(config)) => {
                let applied = self.apply(&config);
                match applied {
                    Ok(()) => {
                        self.stats.configs += 1;
                        Some(Message::ConfigAck(ConfigAck {
                            crc32: self.pending_crc,
                        }))
                    }
                    Err(e) if e.reason == Reason::OverCapacity => {
                        Some(nack_for(NackCode::CapacityExceeded, &e))
                    }
                    Err(e) => Some(nack_for(NackCode::InvalidConfig, &e)),
                }
            }
        }
    }

    /// Validates a complete wire Config and, if it is valid, replaces the planner's, in place
    /// (see `Planner::reconfigure_from`): the first Config turns the placeholder planner of
    /// `Server::new` into the real one. A frame of its own, so that the planner-side copy of
    /// the Config does not sit on the stack beside the assembler's.
    #[inline(never)]
    fn apply(&mut self, config: &protocol::Config) -> Result<(), ConfigError> {
        // The Config is read where parse_config put it: moving it out of the Result would
        // be one more copy on the Config path's stack, the firmware's peak
        // (docs/PERFORMANCE.md, “Firmware under QEMU”).
        let mut converted = wire::parse_config::<F>(config);
        let c = match &mut converted {
            Ok(c) => c,
            Err(e) => return Err(*e),
        };
        self.planner.reconfigure_from(c)?;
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
                    TickStatus::Planned(Status::BudgetExhausted) => {
                        protocol::Status::BudgetExhausted
                    }
                    // A non-finite residual (best iterate) or a non-finite problem (stop).
                    TickStatus::Planned(Status::NumericalFault) | TickStatus::SolverFault => {
                        protocol::Status::NumericalFault
                    }
                };
                let commands: Vec<Command, { protocol::MAX_ROBOTS }> =
                    gather(out.commands.iter().map(|c| Command {
                        vel_mm_s: [
                            mm_s_from_mps(c[0].to_single()),
                            mm_s_from_mps(c[1].to_single()),
                        ],
                    }));
                Message::TickOutput(WireTickOutput {
                    commands,
                    telemetry: Telemetry {
                        status,
                        iterations: out.iterations,
                        objective: out.objective.to_single(),
                        trace: gather(out.traces.iter().map(|v| v.to_single())),
                        cost,
                    },
                })
            }
            Err(e @ TickError::Stale { .. }) => nack_for(NackCode::StaleSequence, &e),
            Err(e) => nack_for(NackCode::InvalidInput, &e),
        }
    }
}

/// Why [`run`] stopped.
#[derive(Debug)]
pub enum ServeError<E> {
    /// The transport's reader ended or failed (a rejected frame is skipped, not an error).
    Recv(RecvError<E>),
    /// The transport failed to send an answer.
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

/// [`Server::handle`]'s answer to a frame `t` received, with a HelloAck's nonce made by `t`'s
/// [`protocol::LinkAuth::planner_nonce`] from the Hello's nonce and `clock`'s entropy: sending
/// that HelloAck then puts the session it names in the transport as pending (SPEC.md §4.1).
pub fn answer<T, F>(
    t: &mut Transport<T>,
    server: &mut Server<F>,
    header: &Header,
    msg: &Message,
    clock: &mut impl CostClock,
) -> Option<Message>
where
    T: embedded_io::Read + embedded_io::Write,
    F: Kernel,
{
    let mut reply = server.handle(header, msg, clock);
    fill_nonce(t, &mut reply, msg, clock);
    reply
}

/// Writes the planner's nonce into `reply` if it is the HelloAck to the Hello `msg`: in place,
/// so that the loop holds one Message, not a copy (the MCU's stack, docs/PERFORMANCE.md).
fn fill_nonce<T: embedded_io::Read + embedded_io::Write>(
    t: &mut Transport<T>,
    reply: &mut Option<Message>,
    msg: &Message,
    clock: &mut impl CostClock,
) {
    if let (Some(Message::HelloAck(ack)), Message::Hello(hello)) = (reply, msg) {
        let entropy = clock.entropy();
        ack.nonce_p = t.auth_mut().planner_nonce(entropy, &hello.nonce_h);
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
        // move is a copy of a whole Message on the stack (docs/PERFORMANCE.md, “Firmware
        // under QEMU”).
        let received = t.recv();
        if let Ok((header, msg)) = &received {
            let mut reply = server.handle(header, msg, clock);
            fill_nonce(t, &mut reply, msg, clock);
            if let Some(reply) = &reply {
                t.send(header.seq, reply).map_err(ServeError::Send)?;
            }
            continue;
        }
        match received {
            Err(RecvError::Decode(_)) | Ok(_) => continue,
            Err(e) => return Err(ServeError::Recv(e)),
        }
    }
}

/// A Nack's detail shown as text ([`describe_detail`]): `format!("{}", Detail(&nack.detail))`.
pub struct Detail<'a>(pub &'a str);

impl Describe for Detail<'_> {
    fn describe(&self, out: &mut dyn Sink) {
        describe_detail(self.0, out);
    }
}

impl core::fmt::Display for Detail<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        protocol::describe::display(self, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::describe::Text;
    use protocol::ChunkError;

    /// A coded Nack detail reads as the error's own text; any other detail as it is.
    fn read(detail: &str) -> Text<96> {
        let mut t = Text::new();
        describe_detail(detail, &mut t);
        t
    }

    fn coded(e: &impl Coded) -> Text<64> {
        let mut t = Text::new();
        e.write_code(&mut t);
        t
    }

    fn text(e: &impl Describe) -> Text<96> {
        let mut t = Text::new();
        e.describe(&mut t);
        t
    }

    #[test]
    fn a_coded_detail_reads_as_the_errors_text() {
        let config = ConfigError::new(
            crate::model::Field::SensingCov(0),
            Reason::NotPositiveDefinite,
        );
        // SPEC §5.6's example.
        assert_eq!(coded(&config).as_str(), "#C23.0.5");
        assert_eq!(
            read(coded(&config).as_str()).as_str(),
            "sensing_zones[0].cov: not positive definite"
        );
        let ticks = [
            TickError::Stale {
                seq: 7,
                last: u32::MAX,
            },
            TickError::RobotCount {
                got: 3,
                expected: 4,
            },
            TickError::Time,
            TickError::NoPosition { robot: 2 },
        ];
        for e in ticks {
            assert_eq!(TickError::parse_code(coded(&e).as_str()), Some(e));
            assert_eq!(read(coded(&e).as_str()), text(&e));
        }
        let chunk = ChunkError::OutOfOrder {
            expected: 1,
            got: 4,
        };
        assert_eq!(read(coded(&chunk).as_str()), text(&chunk));
        assert_eq!(TickError::from_code([2, 1, 0]), None);
        assert_eq!(TickError::from_code([1, 256, 0]), None);
        for plain in ["send a Config first", "5", "#Z1.2.3", ""] {
            assert_eq!(read(plain).as_str(), plain);
        }
        let mut shown = heapless::String::<96>::new();
        core::fmt::write(
            &mut shown,
            format_args!("{}", Detail(coded(&config).as_str())),
        )
        .unwrap();
        assert_eq!(
            shown.as_str(),
            "sensing_zones[0].cov: not positive definite"
        );
    }
}
