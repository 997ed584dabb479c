//! Links to the planner: whatever carries protocol frames between the world and the planner.
//!
//! Every link encodes and decodes every frame through [`protocol::Transport`], so the in-process
//! link exercises the same bytes as a pseudo-terminal or a board's UART:
//!
//! | link | [`LinkKind`] | the planner |
//! |---|---|---|
//! | [`InProcLink`] | `inproc` | a [`planner::serve::Server`] in this process, behind an in-memory byte pipe |
//! | [`PtyLink::spawn`] | `pty` | `host planner --port PTY`, a child process on a pseudo-terminal pair |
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

use std::cell::RefCell;
use std::collections::VecDeque;
use std::fmt;
use std::io;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

use embedded_io_adapters::std::FromStd;
use planner::serve::{CostClock, Server};
use planner::{Kernel, Real};
use protocol::{DecoderStats, Header, Message, RecvError, SendError, TickOutput, Transport};
use qemu_link::QemuLink;
use serde::Serialize;
use serialport::{SerialPort, TTYPort};

use crate::fault::{FaultConfig, FaultStats, Faulty};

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
    /// The receiving decoder's counters (bad CRC, malformed, …).
    pub decoder: DecoderStats,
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

// ---------------------------------------------------------------------------------------------
// In-process

type Queue = Rc<RefCell<VecDeque<u8>>>;

/// One end of an in-memory byte pipe. A read of an empty pipe returns 0 bytes (end of stream,
/// for now): the in-process link is single-threaded and runs the planner side between the
/// host's send and receive.
#[derive(Debug, Clone, Default)]
pub struct PipeEnd {
    rx: Queue,
    tx: Queue,
}

impl PipeEnd {
    /// Two connected ends.
    pub fn pair() -> (PipeEnd, PipeEnd) {
        let (a, b) = (Queue::default(), Queue::default());
        (
            PipeEnd {
                rx: a.clone(),
                tx: b.clone(),
            },
            PipeEnd { rx: b, tx: a },
        )
    }
}

impl io::Read for PipeEnd {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let mut q = self.rx.borrow_mut();
        let n = buf.len().min(q.len());
        for (dst, src) in buf.iter_mut().zip(q.drain(..n)) {
            *dst = src;
        }
        Ok(n)
    }
}

/// A read of an empty pipe returns 0 at once; the timeout is not used.
impl Port for PipeEnd {
    fn set_read_timeout(&mut self, _timeout: Duration) -> io::Result<()> {
        Ok(())
    }
}

impl io::Write for PipeEnd {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.tx.borrow_mut().extend(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// The planner in this process: a [`Server`] behind its own [`Transport`], connected to the
/// host's transport by an in-memory byte pipe. Deterministic and single-threaded: each
/// [`Link::send`] lets the server consume every complete frame and write its answers.
pub struct InProcLink<F: Real> {
    host: Transport<FromStd<Faulty<PipeEnd>>>,
    planner: Transport<FromStd<PipeEnd>>,
    server: Server<F>,
    clock: MicrosClock,
    stats: LinkStats,
    replies: Vec<(u32, TickOutput)>,
}

impl<F: Kernel> Default for InProcLink<F> {
    fn default() -> Self {
        Self::new()
    }
}

impl<F: Kernel> InProcLink<F> {
    /// A fresh, unconfigured planner.
    pub fn new() -> Self {
        Self::with_faults(FaultConfig::default(), 0)
    }

    /// A fresh planner behind a pipe with the faults of `faults`, drawn from `seed`.
    pub fn with_faults(faults: FaultConfig, seed: u64) -> Self {
        let (h, p) = PipeEnd::pair();
        InProcLink {
            host: Transport::new(FromStd::new(Faulty::new(h, faults, seed))),
            planner: Transport::new(FromStd::new(p)),
            server: Server::new(),
            clock: MicrosClock::default(),
            stats: LinkStats::default(),
            replies: Vec::new(),
        }
    }

    /// Every TickOutput the planner wrote, with its header's seq, in order: what it sent,
    /// before any fault on the way back.
    pub fn planner_replies(&self) -> &[(u32, TickOutput)] {
        &self.replies
    }

    /// The planner-side decoder's counters (frames from the host).
    pub fn planner_decoder_stats(&self) -> DecoderStats {
        self.planner.stats()
    }

    /// The planner-side server (its counters, its planner).
    pub fn server(&self) -> &Server<F> {
        &self.server
    }

    fn pump(&mut self) -> Result<(), LinkError> {
        loop {
            match self.planner.recv() {
                Ok((header, msg)) => {
                    if let Some(reply) = self.server.handle(&header, &msg, &mut self.clock) {
                        if let Message::TickOutput(out) = &reply {
                            self.replies.push((header.seq, out.clone()));
                        }
                        self.planner
                            .send(header.seq, &reply)
                            .map_err(|e| LinkError::Encode(e.to_string()))?;
                    }
                }
                Err(RecvError::Decode(_)) => continue,
                Err(RecvError::Eof) => return Ok(()),
                Err(RecvError::Io(e)) => return Err(LinkError::Closed(e.to_string())),
            }
        }
    }
}

impl<F: Kernel> Link for InProcLink<F> {
    fn kind(&self) -> LinkKind {
        LinkKind::Inproc
    }

    fn send(&mut self, seq: u32, msg: &Message) -> Result<(), LinkError> {
        self.host.send(seq, msg).map_err(send_error)?;
        self.stats.frames_sent += 1;
        self.pump()
    }

    /// Waits (sleeping) only for frames the fault injector holds back and releases before the
    /// timeout; otherwise the server has run and nothing more will come.
    fn recv(&mut self, timeout: Duration) -> Result<(Header, Message), LinkError> {
        let deadline = Instant::now() + timeout;
        loop {
            let faulty = self.host.inner_mut().inner_mut();
            faulty
                .poll()
                .map_err(|e| LinkError::Closed(e.to_string()))?;
            self.pump()?;
            match self.host.recv() {
                Ok(m) => {
                    self.stats.frames_received += 1;
                    return Ok(m);
                }
                Err(RecvError::Decode(_)) => continue,
                Err(RecvError::Eof) => {
                    let next = self.host.inner().inner().next_release();
                    match next {
                        Some(t) if t <= deadline => {
                            std::thread::sleep(t.saturating_duration_since(Instant::now()));
                        }
                        _ => return Err(LinkError::Timeout),
                    }
                }
                Err(RecvError::Io(e)) => return Err(LinkError::Closed(e.to_string())),
            }
        }
    }

    fn stats(&self) -> LinkStats {
        LinkStats {
            decoder: self.host.stats(),
            faults: self.host.inner().inner().stats(),
            ..self.stats
        }
    }

    fn begin_tick(&mut self, tick: u32) {
        self.host.inner_mut().inner_mut().begin_tick(tick);
    }
}

fn send_error(e: SendError<io::Error>) -> LinkError {
    match e {
        SendError::Encode(e) => LinkError::Encode(e.to_string()),
        SendError::Io(e) => LinkError::Closed(format!("write: {e}")),
    }
}

// ---------------------------------------------------------------------------------------------
// Serial devices and pseudo-terminals

/// A byte stream to a planner whose reads can be given a timeout: a serial device or
/// pseudo-terminal ([`TTYPort`]), or the firmware's UART under QEMU ([`QemuLink`]).
pub trait Port: io::Read + io::Write {
    /// How long the next `read` may wait for its first byte before failing with `TimedOut`.
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()>;
    /// What is known about the other side when the link failed.
    fn peer_status(&mut self) -> Option<String> {
        None
    }
}

impl Port for TTYPort {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.set_timeout(timeout)
            .map_err(|e| io::Error::other(e.to_string()))
    }
}

impl Port for QemuLink {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        QemuLink::set_read_timeout(self, timeout);
        Ok(())
    }

    /// Whether QEMU still runs, and the last lines the firmware printed (a panic's message).
    fn peer_status(&mut self) -> Option<String> {
        let state = match self.wait_exit(Duration::ZERO) {
            Ok(status) => format!("QEMU exited ({status})"),
            Err(e) if e.kind() == io::ErrorKind::TimedOut => "QEMU is still running".to_string(),
            Err(e) => format!("QEMU: {e}"),
        };
        let console = self.console();
        let tail: Vec<&str> = console
            .iter()
            .rev()
            .filter(|l| !l.starts_with("stack: "))
            .take(3)
            .map(String::as_str)
            .collect();
        Some(if tail.is_empty() {
            state
        } else {
            let tail: Vec<&str> = tail.into_iter().rev().collect();
            format!("{state}; its console ends: {}", tail.join(" | "))
        })
    }
}

/// A port whose every read waits at most until a deadline.
pub struct DeadlinePort<P> {
    port: P,
    deadline: Instant,
}

impl<P: Port> io::Read for DeadlinePort<P> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let left = self.deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(io::ErrorKind::TimedOut.into());
        }
        self.port.set_read_timeout(left)?;
        match self.port.read(buf) {
            // A serial read never returns 0 bytes unless the other side is gone.
            Ok(0) => Err(io::ErrorKind::UnexpectedEof.into()),
            other => other,
        }
    }
}

impl<P: Port> io::Write for DeadlinePort<P> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.port.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.port.flush()
    }
}

/// A planner on a [`Port`]: a serial device or a pseudo-terminal ([`PtyLink`]; for a spawned
/// planner, its process), or the firmware under QEMU ([`QemuPortLink`]). One implementation
/// of [`Link`] for every byte stream with a read timeout.
pub struct SerialLink<P: Port> {
    transport: Transport<FromStd<DeadlinePort<Faulty<P>>>>,
    kind: LinkKind,
    child: Option<Child>,
    /// The slave end, held open until the child has answered, so that the first bytes are not
    /// lost while it starts.
    slave: Option<TTYPort>,
    stats: LinkStats,
    respawn: Option<Respawn<P>>,
}

/// Starts the peer again: its new port, its process, the slave end to hold until it answers.
type Respawn<P> = Box<dyn FnMut() -> io::Result<(P, Child, TTYPort)>>;

/// A planner on a serial device or a pseudo-terminal.
pub type PtyLink = SerialLink<TTYPort>;

/// The firmware under QEMU (`qemu_link::QemuLink`), link kind `qemu`. Dropping it kills QEMU.
pub type QemuPortLink = SerialLink<QemuLink>;

impl SerialLink<QemuLink> {
    /// The firmware's UART under QEMU, as booted by [`QemuLink::boot`].
    pub fn qemu(link: QemuLink) -> QemuPortLink {
        SerialLink::new(link, LinkKind::Qemu, None, None)
    }

    /// The QEMU process and its console.
    pub fn qemu_link(&self) -> &QemuLink {
        self.transport.inner().inner().port.inner()
    }
}

impl SerialLink<TTYPort> {
    /// Opens a pseudo-terminal pair and starts `program args… --port <slave>` on it;
    /// [`Link::restart`] does the same again on a new pair.
    pub fn spawn(program: &Path, args: &[String]) -> io::Result<PtyLink> {
        let (master, child, slave) = spawn_on_pty(program, args)?;
        let mut link = PtyLink::new(master, LinkKind::Pty, Some(child), Some(slave));
        let (program, args) = (program.to_path_buf(), args.to_vec());
        link.respawn = Some(Box::new(move || spawn_on_pty(&program, &args)));
        Ok(link)
    }

    /// Opens a serial device on which a planner is already running (a board).
    pub fn open(device: &str, baud: u32) -> io::Result<PtyLink> {
        let port = serialport::new(device, baud)
            .timeout(Duration::from_secs(1))
            .open_native()
            .map_err(|e| io::Error::other(format!("{device}: {e}")))?;
        Ok(PtyLink::new(port, LinkKind::Serial, None, None))
    }

    /// The child's process id, for a spawned planner.
    pub fn child_id(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }
}

/// Opens a pseudo-terminal pair and starts `program args… --port <slave>` on it.
fn spawn_on_pty(program: &Path, args: &[String]) -> io::Result<(TTYPort, Child, TTYPort)> {
    let (master, slave) = TTYPort::pair().map_err(|e| io::Error::other(e.to_string()))?;
    let name = slave
        .name()
        .ok_or_else(|| io::Error::other("the pseudo-terminal has no name"))?;
    let child = Command::new(program)
        .args(args)
        .arg("--port")
        .arg(&name)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", program.display())))?;
    Ok((master, child, slave))
}

impl<P: Port> SerialLink<P> {
    fn new(port: P, kind: LinkKind, child: Option<Child>, slave: Option<TTYPort>) -> Self {
        SerialLink {
            transport: Transport::new(FromStd::new(DeadlinePort {
                port: Faulty::new(port, FaultConfig::default(), 0),
                deadline: Instant::now(),
            })),
            kind,
            child,
            slave,
            stats: LinkStats::default(),
            respawn: None,
        }
    }

    /// The same link with the faults of `faults` on its byte stream, drawn from `seed`.
    pub fn with_faults(mut self, faults: FaultConfig, seed: u64) -> Self {
        self.transport
            .inner_mut()
            .inner_mut()
            .port
            .set_faults(faults, seed);
        self
    }
}

impl<P: Port> Link for SerialLink<P> {
    fn kind(&self) -> LinkKind {
        self.kind
    }

    fn send(&mut self, seq: u32, msg: &Message) -> Result<(), LinkError> {
        self.transport.send(seq, msg).map_err(send_error)?;
        self.stats.frames_sent += 1;
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<(Header, Message), LinkError> {
        self.transport.inner_mut().inner_mut().deadline = Instant::now() + timeout;
        loop {
            match self.transport.recv() {
                Ok(m) => {
                    self.stats.frames_received += 1;
                    return Ok(m);
                }
                Err(RecvError::Decode(_)) => continue,
                Err(RecvError::Eof) => return Err(LinkError::Closed("end of stream".into())),
                Err(RecvError::Io(e)) if e.kind() == io::ErrorKind::TimedOut => {
                    return Err(LinkError::Timeout)
                }
                Err(RecvError::Io(e)) => return Err(LinkError::Closed(e.to_string())),
            }
        }
    }

    fn stats(&self) -> LinkStats {
        LinkStats {
            decoder: self.transport.stats(),
            faults: self.transport.inner().inner().port.stats(),
            ..self.stats
        }
    }

    fn begin_tick(&mut self, tick: u32) {
        self.transport.inner_mut().inner_mut().port.begin_tick(tick);
    }

    fn peer_status(&mut self) -> Option<String> {
        let Some(child) = self.child.as_mut() else {
            return self.transport.inner_mut().inner_mut().port.peer_status();
        };
        match child.try_wait() {
            Ok(Some(status)) => Some(format!("the planner process exited ({status})")),
            Ok(None) => Some(format!(
                "the planner process {} is still running",
                child.id()
            )),
            Err(e) => Some(format!("the planner process: {e}")),
        }
    }

    fn connected(&mut self) {
        self.slave = None;
    }

    fn restart(&mut self) -> Result<Option<String>, LinkError> {
        let Some(respawn) = self.respawn.as_mut() else {
            return Ok(None);
        };
        let fate = match self.child.take() {
            Some(mut old) => {
                let _ = old.kill();
                match old.wait() {
                    Ok(status) => format!("the planner process {} exited ({status})", old.id()),
                    Err(e) => format!("the planner process {}: {e}", old.id()),
                }
            }
            None => "no planner process".to_string(),
        };
        let (port, child, slave) =
            respawn().map_err(|e| LinkError::Closed(format!("restarting the planner: {e}")))?;
        self.transport
            .inner_mut()
            .inner_mut()
            .port
            .replace_inner(port);
        self.child = Some(child);
        self.slave = Some(slave);
        Ok(Some(fate))
    }
}

impl<P: Port> Drop for SerialLink<P> {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            // The planner would exit by itself once the master closes; do not leave it behind.
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
