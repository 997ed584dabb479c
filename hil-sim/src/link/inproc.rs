//! The planner in this process: a [`Server`] behind an in-memory byte pipe ([`PipeEnd`]), every
//! frame through [`protocol::Transport`] and the fault injector like any other link.

use std::time::{Duration, Instant};

use embedded_io_adapters::std::FromStd;
use planner::serve::Server;
use planner::Kernel;
use protocol::{
    DecoderStats, Header, Key, LinkAuth, Message, RecvError, Role, TickOutput, Transport,
};

use super::fault::{FaultConfig, Faulty};
use super::port::PipeEnd;
use super::{send_error, Link, LinkError, LinkKind, LinkStats, MicrosClock};

/// The planner in this process: a [`Server`] behind its own [`Transport`], connected to the
/// host's transport by an in-memory byte pipe. Deterministic and single-threaded: each
/// [`Link::send`] lets the server consume every complete frame and write its answers.
pub struct InProcLink<F: Kernel> {
    host: Transport<FromStd<Faulty<PipeEnd>>>,
    planner: Transport<FromStd<PipeEnd>>,
    server: Server<F>,
    clock: MicrosClock,
    stats: LinkStats,
    replies: Vec<(u32, TickOutput)>,
    /// Keep every TickOutput in `replies` (the default; [`InProcLink::forget_replies`]: not).
    keep_replies: bool,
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
        // Both ends are this process's: a fresh random key for each link.
        let key = super::keys::random_key().expect("the OS random generator");
        Self::with_key(&key, faults, seed)
    }

    /// A link whose two ends hold `key`.
    pub fn with_key(key: &Key, faults: FaultConfig, seed: u64) -> Self {
        let (h, p) = PipeEnd::pair();
        InProcLink {
            host: Transport::new(
                FromStd::new(Faulty::new(h, faults, seed)),
                LinkAuth::new(Role::Host, key),
            ),
            planner: Transport::new(FromStd::new(p), LinkAuth::new(Role::Planner, key)),
            server: Server::new(),
            clock: MicrosClock::default(),
            stats: LinkStats::default(),
            replies: Vec::new(),
            keep_replies: true,
        }
    }

    /// Keeps no record of the planner's replies ([`InProcLink::planner_replies`] stays
    /// empty), so that a long run's memory does not grow with its ticks (`vigil sil`).
    pub fn forget_replies(mut self) -> Self {
        self.keep_replies = false;
        self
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
                    let reply = planner::serve::answer(
                        &mut self.planner,
                        &mut self.server,
                        &header,
                        &msg,
                        &mut self.clock,
                    );
                    if let Some(reply) = reply {
                        if let Message::TickOutput(out) = &reply {
                            if self.keep_replies {
                                self.replies.push((header.seq, out.clone()));
                            }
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
            insecure: self.host.auth().is_insecure(),
            ..self.stats
        }
    }

    fn begin_tick(&mut self, tick: u32) {
        self.host.inner_mut().inner_mut().begin_tick(tick);
    }
}
