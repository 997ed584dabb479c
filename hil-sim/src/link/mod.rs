//! Links to the planner: whatever carries protocol frames between the world and the planner.
//!
//! Every link encodes and decodes every frame through [`protocol::Transport`], so the in-process
//! link exercises the same bytes as a pseudo-terminal or a board's UART:
//!
//! | link | [`LinkKind`] | the planner |
//! |---|---|---|
//! | [`InProcLink`] | `inproc` | a [`planner::serve::Server`] in this process, behind an in-memory byte pipe |
//! | [`PtyLink::spawn`] | `pty` | `vigil planner --port PTY`, a child process on a pseudo-terminal pair |
//! | [`PtyLink::open`] | `serial` | an already running planner on a serial device (a board) |
//! | [`SerialLink::qemu`] | `qemu` | the firmware image under QEMU (`qemu_link::QemuLink`), on its emulated UART |
//!
//! The last three are one [`SerialLink`] over a [`Port`] (a byte stream with a read timeout).
//!
//! A link hands back only frames that passed every check; rejected frames are counted by the
//! decoder ([`LinkStats::decoder`]) and skipped. [`Link::recv`] returns [`LinkError::Timeout`]
//! when nothing valid arrived in time, and [`LinkError::Closed`] when the peer is gone.
//!
//! Every link's byte stream goes through a [`Faulty`] injector (pass-through unless given a
//! [`FaultConfig`] by `with_faults`).
//!
//! Layers, bottom up, each using only the ones below it:
//! - [`port`]: byte streams with a read timeout ([`Port`]), the in-process pipe;
//! - [`fault`]: the fault injector, a [`Port`] wrapping a [`Port`];
//! - this module: the [`Link`] trait, its errors and counters;
//! - [`inproc`], [`serial`]: the links, a transport over a faulty port;
//! - [`keys`]: team keys (key files, fresh random keys, nonces).
//!
//! Every link is authenticated (protocol/SPEC.md §4.1): it is built with the team key its
//! planner holds (a fresh random one when this process starts the planner too, `--key FILE`
//! for a board, [`protocol::Key::INSECURE`] only when asked for with `--insecure`).
//!
//! [`InProcLink`]: inproc::InProcLink
//! [`PtyLink::spawn`]: serial::PtyLink::spawn
//! [`PtyLink::open`]: serial::PtyLink::open
//! [`SerialLink::qemu`]: serial::SerialLink::qemu
//! [`SerialLink`]: serial::SerialLink
//! [`Port`]: port::Port
//! [`Faulty`]: fault::Faulty
//! [`FaultConfig`]: fault::FaultConfig

pub mod fault;
pub mod inproc;
pub mod keys;
pub mod port;
pub mod serial;

use std::fmt;
use std::io;
use std::time::{Duration, Instant};

use planner::serve::CostClock;
use protocol::{DecoderStats, Header, Message, SendError};
use serde::Serialize;

use fault::FaultStats;

/// Which kind of link a run used (`summary.json`'s `link`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LinkKind {
    /// The planner as a child process on a pseudo-terminal.
    Pty,
    /// The planner in this process behind an in-memory byte pipe.
    Inproc,
    /// The firmware under QEMU, on its emulated UART.
    Qemu,
    /// A board on a serial device.
    Serial,
}

impl fmt::Display for LinkKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LinkKind::Pty => "pty",
            LinkKind::Inproc => "inproc",
            LinkKind::Qemu => "qemu",
            LinkKind::Serial => "serial",
        })
    }
}

/// Counters of one link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Frames written.
    pub frames_sent: u64,
    /// Frames that passed every check.
    pub frames_received: u64,
    /// The receiving decoder's counters (bad CRC, malformed, …, failed authentication,
    /// replays).
    pub decoder: DecoderStats,
    /// Whether the link's team key is the insecure all-zero key.
    pub insecure: bool,
    /// Faults injected on the link, per direction.
    pub faults: FaultStats,
}

/// Why a link call failed.
#[derive(Debug)]
pub enum LinkError {
    /// Nothing valid arrived within the timeout.
    Timeout,
    /// The peer closed the link or vanished (end of stream, I/O error on the device).
    Closed(String),
    /// A message could not be encoded (a bug on this side).
    Encode(String),
}

impl fmt::Display for LinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkError::Timeout => f.write_str("timed out waiting for the planner"),
            LinkError::Closed(why) => write!(f, "link to the planner closed: {why}"),
            LinkError::Encode(why) => write!(f, "cannot encode a frame: {why}"),
        }
    }
}

impl std::error::Error for LinkError {}

/// A bidirectional message link to a planner.
pub trait Link {
    /// What kind of link this is.
    fn kind(&self) -> LinkKind;
    /// Encodes and writes one frame.
    fn send(&mut self, seq: u32, msg: &Message) -> Result<(), LinkError>;
    /// The next frame that passes every check, waiting at most `timeout`.
    fn recv(&mut self, timeout: Duration) -> Result<(Header, Message), LinkError>;
    /// Counters so far.
    fn stats(&self) -> LinkStats;
    /// What is known about the peer when the link failed (e.g. the planner process's exit).
    fn peer_status(&mut self) -> Option<String> {
        None
    }
    /// Called once the session is established (after HelloAck).
    fn connected(&mut self) {}
    /// Called by the run loop before each tick's exchange (arms fault injection).
    fn begin_tick(&mut self, _tick: u32) {}
    /// Starts the planner afresh after the link closed, if this link started it (a spawned
    /// planner process): `Ok(None)` when it cannot, else what became of the old one. The
    /// session must then be set up again.
    fn restart(&mut self) -> Result<Option<String>, LinkError> {
        Ok(None)
    }
}

/// The planner's cost clock on the host: microseconds of wall time.
#[derive(Debug, Clone, Copy)]
pub struct MicrosClock(Instant);

impl Default for MicrosClock {
    fn default() -> Self {
        MicrosClock(Instant::now())
    }
}

impl CostClock for MicrosClock {
    fn start(&mut self) {
        self.0 = Instant::now();
    }
    fn elapsed(&mut self) -> u32 {
        u32::try_from(self.0.elapsed().as_micros()).unwrap_or(u32::MAX)
    }
}

fn send_error(e: SendError<io::Error>) -> LinkError {
    match e {
        SendError::Encode(e) => LinkError::Encode(e.to_string()),
        SendError::Io(e) => LinkError::Closed(format!("write: {e}")),
    }
}
