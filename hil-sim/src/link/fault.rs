//! Fault injection on a link's byte stream (in the manner of smoltcp's `FaultInjector`).
//!
//! [`Faulty`] sits between a link's [`protocol::Transport`] and the byte stream to the planner
//! (a pipe, a pty, a serial device, QEMU's UART). It cuts each direction into frames at the
//! 0x00 delimiter and, per frame, drops it, duplicates it, corrupts it (flips 1–3 distinct bits
//! of its COBS bytes, never creating or destroying a delimiter, so that one corrupted frame is
//! exactly one frame the receiving decoder rejects) or delays it by a fixed time. The draws
//! come from ChaCha8 streams of the run's seed, one per direction, so an in-process run with
//! faults is reproducible.
//!
//! Faults are armed by the run loop's first tick ([`Faulty::begin_tick`]): Hello and the
//! Config go through untouched, so that a faulty link tests the tick exchange and not the
//! session set-up. `outage=A..B` drops every frame, both ways, of ticks A to B−1.

use std::collections::VecDeque;
use std::fmt;
use std::io;
use std::ops::Range;
use std::str::FromStr;
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::port::Port;

/// What to inject (`--faults drop=P,corrupt=P,dup=P,delay=MS,delay_p=P,outage=A..B`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultConfig {
    /// Probability that a frame is dropped.
    pub drop: f64,
    /// Probability that a frame (each copy of a duplicated one) is corrupted.
    pub corrupt: f64,
    /// Probability that a frame is sent twice.
    pub dup: f64,
    /// How long a delayed frame is held.
    pub delay: Duration,
    /// Probability that a frame is delayed (1 when `delay` is given without it).
    pub delay_p: f64,
    /// Ticks during which every frame is dropped.
    pub outage: Option<Range<u32>>,
}

impl FaultConfig {
    /// Whether anything is injected at all.
    pub fn is_active(&self) -> bool {
        self.drop > 0.0
            || self.corrupt > 0.0
            || self.dup > 0.0
            || (self.delay > Duration::ZERO && self.delay_p > 0.0)
            || self.outage.as_ref().is_some_and(|r| !r.is_empty())
    }
}

impl FromStr for FaultConfig {
    type Err = String;

    /// `key=value` pairs separated by commas; errors name the key and the reason.
    fn from_str(s: &str) -> Result<Self, String> {
        let mut c = FaultConfig::default();
        let mut delay_p = None;
        for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| format!("{item}: expected key=value"))?;
            let (key, value) = (key.trim(), value.trim());
            let prob = || -> Result<f64, String> {
                let p: f64 = value
                    .parse()
                    .map_err(|_| format!("{key}: {value:?} is not a number"))?;
                if (0.0..=1.0).contains(&p) {
                    Ok(p)
                } else {
                    Err(format!("{key}: {value} is not a probability in [0, 1]"))
                }
            };
            match key {
                "drop" => c.drop = prob()?,
                "corrupt" => c.corrupt = prob()?,
                "dup" => c.dup = prob()?,
                "delay_p" => delay_p = Some(prob()?),
                "delay" => {
                    let ms: u64 = value.parse().map_err(|_| {
                        format!("{key}: {value:?} is not a whole number of milliseconds")
                    })?;
                    c.delay = Duration::from_millis(ms);
                }
                "outage" => {
                    let (a, b) = value
                        .split_once("..")
                        .ok_or_else(|| format!("{key}: {value:?} is not a tick range A..B"))?;
                    let tick = |t: &str| {
                        t.trim()
                            .parse::<u32>()
                            .map_err(|_| format!("{key}: {t:?} is not a tick number"))
                    };
                    let (a, b) = (tick(a)?, tick(b)?);
                    if a >= b {
                        return Err(format!("{key}: {value} is empty (A must be below B)"));
                    }
                    c.outage = Some(a..b);
                }
                other => {
                    return Err(format!(
                        "{other}: unknown key (drop, corrupt, dup, delay, delay_p, outage)"
                    ))
                }
            }
        }
        c.delay_p = delay_p.unwrap_or(if c.delay > Duration::ZERO { 1.0 } else { 0.0 });
        Ok(c)
    }
}

/// Faults injected in one direction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct FaultCounts {
    /// Frames dropped (outage included).
    pub dropped: u64,
    /// Frame copies corrupted.
    pub corrupted: u64,
    /// Frames duplicated.
    pub duplicated: u64,
    /// Frames delayed.
    pub delayed: u64,
}

impl FaultCounts {
    /// Both counts added.
    pub fn plus(self, o: FaultCounts) -> FaultCounts {
        FaultCounts {
            dropped: self.dropped + o.dropped,
            corrupted: self.corrupted + o.corrupted,
            duplicated: self.duplicated + o.duplicated,
            delayed: self.delayed + o.delayed,
        }
    }
}

/// Faults injected on a link, per direction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultStats {
    /// On frames from the host to the planner.
    pub to_planner: FaultCounts,
    /// On frames from the planner to the host.
    pub to_host: FaultCounts,
}

impl FaultStats {
    /// Both directions together.
    pub fn total(&self) -> FaultCounts {
        self.to_planner.plus(self.to_host)
    }
}

/// One direction's state.
struct Direction {
    rng: ChaCha8Rng,
    partial: Vec<u8>,
    /// Frames waiting for their release time, in arrival order.
    held: VecDeque<(Instant, Vec<u8>)>,
    counts: FaultCounts,
}

impl Direction {
    fn new(seed: u64, stream: u64) -> Direction {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Direction {
            rng,
            partial: Vec::new(),
            held: VecDeque::new(),
            counts: FaultCounts::default(),
        }
    }

    /// Takes bytes; every complete frame goes through the faults into `held`.
    fn push(&mut self, bytes: &[u8], cfg: &FaultConfig, armed: bool, in_outage: bool) {
        for &b in bytes {
            self.partial.push(b);
            if b == 0 {
                let frame = std::mem::take(&mut self.partial);
                self.frame(frame, cfg, armed, in_outage);
            }
        }
    }

    fn frame(&mut self, frame: Vec<u8>, cfg: &FaultConfig, armed: bool, in_outage: bool) {
        let now = Instant::now();
        // An idle delimiter, or faults not armed yet: through untouched.
        if !armed || frame.len() < 2 {
            self.held.push_back((now, frame));
            return;
        }
        // The draws are made in a fixed order whatever the outcome, so that one fault's
        // probability does not shift another's draws; a corruption's bits come from a stream
        // of their own, seeded by the sixth draw, so that what it draws (which depends on the
        // frame's length and bytes, and so on the telemetry's wall-time cost) never shifts
        // the next frame's draws: the same seed injects the same faults into the same frames.
        let (d, u, c0, c1, l, bits) = (
            self.rng.random::<f64>(),
            self.rng.random::<f64>(),
            self.rng.random::<f64>(),
            self.rng.random::<f64>(),
            self.rng.random::<f64>(),
            self.rng.random::<u64>(),
        );
        if in_outage || d < cfg.drop {
            self.counts.dropped += 1;
            return;
        }
        let copies = if u < cfg.dup {
            self.counts.duplicated += 1;
            2
        } else {
            1
        };
        let release = if cfg.delay > Duration::ZERO && l < cfg.delay_p {
            self.counts.delayed += 1;
            now + cfg.delay
        } else {
            now
        };
        for (k, draw) in [c0, c1].into_iter().take(copies).enumerate() {
            let mut copy = frame.clone();
            if draw < cfg.corrupt {
                let mut own = ChaCha8Rng::seed_from_u64(bits.wrapping_add(k as u64));
                corrupt(&mut own, &mut copy);
                self.counts.corrupted += 1;
            }
            self.held.push_back((release, copy));
        }
    }

    /// Removes and returns every frame whose time has come, in order.
    fn due(&mut self, now: Instant) -> Vec<u8> {
        let mut out = Vec::new();
        let mut later = VecDeque::with_capacity(self.held.len());
        for (t, f) in self.held.drain(..) {
            if t <= now {
                out.extend_from_slice(&f);
            } else {
                later.push_back((t, f));
            }
        }
        self.held = later;
        out
    }

    fn next_release(&self) -> Option<Instant> {
        self.held.iter().map(|(t, _)| *t).min()
    }
}

/// Flips 1–3 distinct bits of `frame` outside its final delimiter, none of them turning a byte
/// into 0x00 (a frame of at least one byte and its delimiter).
fn corrupt(rng: &mut ChaCha8Rng, frame: &mut [u8]) {
    let body = frame.len() - 1;
    let flips = rng.random_range(1..=3usize);
    let mut done: Vec<(usize, u8)> = Vec::with_capacity(flips);
    let mut tries = 0;
    while done.len() < flips && tries < 64 {
        tries += 1;
        let (i, bit) = (rng.random_range(0..body), rng.random_range(0..8u8));
        let mask = 1u8 << bit;
        if done.contains(&(i, bit)) || frame[i] ^ mask == 0 {
            continue;
        }
        frame[i] ^= mask;
        done.push((i, bit));
    }
    if done.is_empty() {
        // Every draw hit a single-bit byte's only bit: set another bit of the first byte.
        frame[0] ^= if frame[0] & 1 == 0 { 1 } else { 2 };
    }
}

/// A byte stream with faults injected per frame in both directions (module docs). Writes are
/// the host's frames to the planner, reads the planner's frames to the host.
pub struct Faulty<S> {
    inner: S,
    cfg: FaultConfig,
    armed: bool,
    tick: u32,
    tx: Direction,
    rx: Direction,
    ready: VecDeque<u8>,
    read_timeout: Duration,
}

impl<S> Faulty<S> {
    /// `inner` with the faults of `cfg`, drawn from `seed`. A default `cfg` passes every byte.
    pub fn new(inner: S, cfg: FaultConfig, seed: u64) -> Faulty<S> {
        Faulty {
            inner,
            cfg,
            armed: false,
            tick: 0,
            tx: Direction::new(seed, STREAM_TO_PLANNER),
            rx: Direction::new(seed, STREAM_TO_HOST),
            ready: VecDeque::new(),
            read_timeout: Duration::ZERO,
        }
    }

    /// Replaces the faults and restarts their draws from `seed`; nothing is armed yet.
    pub fn set_faults(&mut self, cfg: FaultConfig, seed: u64) {
        self.cfg = cfg;
        self.armed = false;
        self.tx = Direction::new(seed, STREAM_TO_PLANNER);
        self.rx = Direction::new(seed, STREAM_TO_HOST);
    }

    /// Swaps the stream underneath (a restarted peer): frames in flight are lost, the counts
    /// and draws go on, and faults are disarmed until the next tick.
    pub fn replace_inner(&mut self, inner: S) -> S {
        self.armed = false;
        for d in [&mut self.tx, &mut self.rx] {
            d.partial.clear();
            d.held.clear();
        }
        self.ready.clear();
        std::mem::replace(&mut self.inner, inner)
    }

    /// The run loop starts tick `tick`: faults are armed from now on.
    pub fn begin_tick(&mut self, tick: u32) {
        self.armed = self.cfg.is_active();
        self.tick = tick;
    }

    /// What was injected so far.
    pub fn stats(&self) -> FaultStats {
        FaultStats {
            to_planner: self.tx.counts,
            to_host: self.rx.counts,
        }
    }

    /// The stream underneath.
    pub fn inner(&self) -> &S {
        &self.inner
    }

    /// The stream underneath.
    pub fn inner_mut(&mut self) -> &mut S {
        &mut self.inner
    }

    /// When the next held frame (either direction) is due.
    pub fn next_release(&self) -> Option<Instant> {
        match (self.tx.next_release(), self.rx.next_release()) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    fn in_outage(&self) -> bool {
        self.armed
            && self
                .cfg
                .outage
                .as_ref()
                .is_some_and(|r| r.contains(&self.tick))
    }
}

impl<S: io::Read + io::Write> Faulty<S> {
    /// Writes the due frames to the planner and makes the due frames from it readable.
    pub fn poll(&mut self) -> io::Result<()> {
        let now = Instant::now();
        let out = self.tx.due(now);
        if !out.is_empty() {
            self.inner.write_all(&out)?;
            self.inner.flush()?;
        }
        let due = self.rx.due(now);
        self.ready.extend(due);
        Ok(())
    }

    fn take_ready(&mut self, buf: &mut [u8]) -> usize {
        let n = buf.len().min(self.ready.len());
        for (dst, src) in buf.iter_mut().zip(self.ready.drain(..n)) {
            *dst = src;
        }
        n
    }
}

const STREAM_TO_PLANNER: u64 = 16;
const STREAM_TO_HOST: u64 = 17;

impl<S: io::Read + io::Write> io::Write for Faulty<S> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let outage = self.in_outage();
        self.tx.push(buf, &self.cfg, self.armed, outage);
        self.poll()?;
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// Reads wait at most the timeout last set by [`Port::set_read_timeout`], released frames
/// included; on a stream whose read returns 0 when empty (the in-process pipe) a read returns
/// 0 at once when nothing is due.
impl<S: Port> io::Read for Faulty<S> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let deadline = Instant::now() + self.read_timeout;
        let mut chunk = [0u8; 256];
        loop {
            self.poll()?;
            let n = self.take_ready(buf);
            if n > 0 {
                return Ok(n);
            }
            let now = Instant::now();
            let wait_until = self
                .next_release()
                .map_or(deadline, |t| t.min(deadline))
                .max(now);
            self.inner.set_read_timeout(wait_until - now)?;
            match self.inner.read(&mut chunk) {
                Ok(0) => return Ok(0),
                Ok(got) => {
                    let outage = self.in_outage();
                    self.rx.push(&chunk[..got], &self.cfg, self.armed, outage);
                }
                Err(e) if e.kind() == io::ErrorKind::TimedOut => {
                    if Instant::now() >= deadline {
                        return Err(e);
                    }
                }
                Err(e) => return Err(e),
            }
        }
    }
}

impl<S: Port> Port for Faulty<S> {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.read_timeout = timeout;
        Ok(())
    }
    fn peer_status(&mut self) -> Option<String> {
        self.inner.peer_status()
    }
}

impl fmt::Display for FaultCounts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "dropped {} corrupted {} duplicated {} delayed {}",
            self.dropped, self.corrupted, self.duplicated, self.delayed
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flag_parses_and_its_errors_name_the_key() {
        let c: FaultConfig = "drop=0.1, corrupt=0.2,dup=0.05,delay=30,outage=100..120"
            .parse()
            .unwrap();
        assert_eq!(
            c,
            FaultConfig {
                drop: 0.1,
                corrupt: 0.2,
                dup: 0.05,
                delay: Duration::from_millis(30),
                delay_p: 1.0,
                outage: Some(100..120),
            }
        );
        assert!(c.is_active());
        assert!(!FaultConfig::default().is_active());
        let err = |s: &str| s.parse::<FaultConfig>().unwrap_err();
        assert_eq!(err("drop=1.5"), "drop: 1.5 is not a probability in [0, 1]");
        assert_eq!(err("corrupt=x"), "corrupt: \"x\" is not a number");
        assert_eq!(
            err("delay=-3"),
            "delay: \"-3\" is not a whole number of milliseconds"
        );
        assert_eq!(
            err("outage=5..5"),
            "outage: 5..5 is empty (A must be below B)"
        );
        assert!(err("jitter=3").starts_with("jitter: unknown key"));
        assert_eq!(err("drop"), "drop: expected key=value");
    }

    #[test]
    fn a_corruption_never_touches_a_delimiter() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for len in 2..40 {
            for fill in [0x01u8, 0x80, 0xff, 0x02] {
                let mut f = vec![fill; len];
                *f.last_mut().unwrap() = 0;
                let before = f.clone();
                corrupt(&mut rng, &mut f);
                assert_ne!(f, before);
                assert_eq!(f.iter().filter(|&&b| b == 0).count(), 1);
                assert_eq!(f.last(), Some(&0));
            }
        }
    }
}
