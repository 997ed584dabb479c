//! Forged and replayed frames over a real pseudo-terminal (issue #14, "Authenticated frames"):
//! the planner's tick loop (`planner::serve::run`, f64) serves the real host on the slave end
//! of a pty while an attacker on the same line injects forged frames between the real host's
//! ticks: frames under random keys, the real host's frames with a bit changed (CRC fixed),
//! replays of this session's frames and of an earlier session's (its Config transfer and its
//! ticks), replays of the planner's own frames (reflection), and replays of old Hellos.
//!
//! Asserted: every forged frame but the replayed Hellos is dropped by the planner's decoder and
//! counted (auth_failed, replayed, unknown_kind, malformed, bad_version); a replayed Hello is
//! answered with a HelloAck (by design: Hellos carry no replay window) but its session is never
//! promoted, so the planner's sessions are exactly the real host's two; the planner applied
//! exactly the real host's two Configs; and every real tick was answered with its TickOutput.
#![allow(
    clippy::cast_possible_truncation,
    reason = "the PRNG's output is reduced on purpose; tick counts are small"
)]

use std::cell::RefCell;
use std::io::{self, Read, Write};
use std::rc::Rc;
use std::thread;
use std::time::{Duration, Instant};

use embedded_io_adapters::std::FromStd;
use hil_sim::link::port::BlockingPort;
use planner::model::{Config, TargetPrior};
use planner::serve::{run, NoClock, Server, ServerStats};
use planner::wire::emit_config;
use protocol::auth::{AuthStats, FrameKey, HOST_TO_PLANNER};
use protocol::frame::{cobs_decode_in_place, cobs_encode, cobs_max_len, FRAME_CRC};
use protocol::{
    encode_signed, ConfigSplitter, DecoderStats, Hello, Key, LinkAuth, Message, Role, TickInput,
    Transport, MAX_FRAME_LEN,
};
use serialport::{SerialPort, TTYPort};
use vigil_test_support::session::three_robots_measuring;
use vigil_test_support::splitmix::SplitMix as Rng;

/// Forged frames injected in all (the "at least 10⁵ attempts").
const FORGED: usize = 100_000;
/// Real ticks of the second session, each after a batch of forged frames.
const TICKS: u32 = 500;

/// Whole frames (delimiter included), as they crossed the line.
type Frames = Rc<RefCell<Vec<Vec<u8>>>>;

/// The real host's end: every frame it writes and reads is kept, for the attacker to replay.
struct Tapped {
    port: TTYPort,
    sent: Frames,
    received: Frames,
    rx_partial: Vec<u8>,
    tx_partial: Vec<u8>,
}

fn split_into(partial: &mut Vec<u8>, bytes: &[u8], out: &Frames) {
    for &b in bytes {
        partial.push(b);
        if b == 0 {
            out.borrow_mut().push(std::mem::take(partial));
        }
    }
}

impl Read for Tapped {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.port.read(buf)?;
        split_into(&mut self.rx_partial, &buf[..n], &self.received);
        Ok(n)
    }
}

impl Write for Tapped {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.port.write(buf)?;
        split_into(&mut self.tx_partial, &buf[..n], &self.sent);
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.port.flush()
    }
}

fn mission() -> Config<f64> {
    let mut c = Config::<f64>::new(3, 0.1, 1.0);
    c.w_control = 1e-3;
    c.targets
        .push(TargetPrior {
            mean: nalgebra::Vector4::new(2.0, 0.0, 0.1, 0.0),
            cov: nalgebra::Matrix4::identity(),
        })
        .unwrap();
    c
}

fn tick(k: u32) -> TickInput {
    three_robots_measuring(k, [2.0 + 0.01 * k as f32, 0.0])
}

type HostTransport = Transport<FromStd<Tapped>>;

/// Waits for the answer to `seq`, skipping what the real host's transport hands back that is
/// not it (none should be: a HelloAck to a replayed Hello fails the host's authentication).
fn answer(host: &mut HostTransport, seq: u32) -> Message {
    loop {
        match host.recv() {
            Ok((h, m)) if h.seq == seq => return m,
            Ok((h, m)) => panic!("unexpected frame for seq {}: {m:?}", h.seq),
            Err(protocol::RecvError::Decode(_)) => continue,
            Err(e) => panic!("waiting for the answer to {seq}: {e}"),
        }
    }
}

/// Hello, then the Config; returns the next seq.
fn open_session(host: &mut HostTransport, nonce: [u8; 16], mut seq: u32) -> u32 {
    host.send(seq, &Message::Hello(Hello::new(nonce))).unwrap();
    assert!(matches!(answer(host, seq), Message::HelloAck(_)));
    for part in ConfigSplitter::new(&emit_config(&mission()).unwrap()).unwrap() {
        seq += 1;
        host.send(seq, &part).unwrap();
    }
    assert!(matches!(answer(host, seq), Message::ConfigAck(_)));
    seq + 1
}

fn serve_tick(host: &mut HostTransport, seq: u32, k: u32) {
    host.send(seq, &Message::TickInput(tick(k))).unwrap();
    match answer(host, seq) {
        Message::TickOutput(out) => assert_eq!(out.commands.len(), 3, "tick {k}"),
        other => panic!("tick {k}: {other:?}"),
    }
}

/// `wire` (a frame with its delimiter) with one bit of its raw frame flipped before the CRC,
/// and the CRC made right again: only the authentication can tell.
fn flip_a_bit(rng: &mut Rng, wire: &[u8]) -> Vec<u8> {
    let mut b = wire.to_vec();
    let n = b.len() - 1;
    let raw_len = cobs_decode_in_place(&mut b[..n]).unwrap();
    let mut raw = b[..raw_len - 4].to_vec();
    let i = rng.below(raw.len());
    raw[i] ^= 1 << rng.below(8);
    raw.extend_from_slice(&FRAME_CRC.checksum(&raw).to_le_bytes());
    let mut out = vec![0u8; cobs_max_len(raw.len()) + 1];
    let m = cobs_encode(&raw, &mut out).unwrap();
    out.truncate(m);
    out.push(0);
    out
}

/// What the attacker sent, by kind.
#[derive(Debug, Default)]
struct Forged {
    random_key: usize,
    flipped: usize,
    replayed_now: usize,
    replayed_old: usize,
    reflected: usize,
    old_hellos: usize,
}

impl Forged {
    fn total(&self) -> usize {
        self.random_key
            + self.flipped
            + self.replayed_now
            + self.replayed_old
            + self.reflected
            + self.old_hellos
    }
}

#[test]
fn a_hundred_thousand_forged_and_replayed_frames_are_refused_and_every_real_tick_is_served() {
    let started = Instant::now();
    let team = Key(Rng(0xACE5).bytes::<32>());
    let (mut master, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    master.set_timeout(Duration::from_secs(10)).unwrap();
    let attacker_port = master
        .try_clone_native()
        .expect("a second handle on the master");

    let planner_key = team.clone();
    let planner = thread::spawn(move || -> (DecoderStats, AuthStats, ServerStats) {
        let auth = LinkAuth::new(Role::Planner, &planner_key);
        let mut t = Transport::new(FromStd::new(BlockingPort(slave)), auth);
        let mut server = Server::<f64>::new();
        // Returns when the host's end is gone (an I/O error on the slave).
        let _ = run(&mut t, &mut server, &mut NoClock);
        (t.stats(), t.auth().stats(), server.stats())
    });

    let sent: Frames = Rc::default();
    let received: Frames = Rc::default();
    let tapped = Tapped {
        port: master,
        sent: Rc::clone(&sent),
        received: Rc::clone(&received),
        rx_partial: Vec::new(),
        tx_partial: Vec::new(),
    };
    let mut host = Transport::new(FromStd::new(tapped), LinkAuth::new(Role::Host, &team));
    let mut attacker = attacker_port;
    let mut rng = Rng(0x0BAD_5EED);

    // The first session: its Hello, its Config transfer and 20 ticks are captured.
    let mut seq = open_session(&mut host, rng.bytes::<16>(), 1);
    for k in 0..20 {
        serve_tick(&mut host, seq, k);
        seq += 1;
    }
    let parts = ConfigSplitter::new(&emit_config(&mission()).unwrap())
        .unwrap()
        .count();
    let old_frames: Vec<Vec<u8>> = sent.borrow_mut().drain(..).collect();
    let old_hello = old_frames[0].clone();
    let old_config: Vec<Vec<u8>> = old_frames[1..=parts].to_vec();
    let old_ticks: Vec<Vec<u8>> = old_frames[1 + parts..].to_vec();
    assert_eq!(old_ticks.len(), 20);
    received.borrow_mut().clear();

    // The second session, set up by the real host; then its ticks, each after a batch of
    // forgeries.
    seq = open_session(&mut host, rng.bytes::<16>(), seq);
    let mut forged = Forged::default();
    let per_tick = FORGED.div_ceil(TICKS as usize);
    let mut buf = [0u8; MAX_FRAME_LEN];
    for k in 0..TICKS {
        let mut batch = Vec::new();
        let now_sent = sent.borrow().clone();
        let now_received = received.borrow().clone();
        while batch.len() < per_tick && forged.total() < FORGED {
            let frame = match rng.below(16) {
                // A frame under a random key: a tick, a Config transfer, a Hello.
                0..=3 => {
                    forged.random_key += 1;
                    let key = FrameKey::new(&Key(rng.bytes::<32>()));
                    let msg = match rng.below(3) {
                        0 => Message::TickInput(tick(k)),
                        1 => ConfigSplitter::new(&emit_config(&mission()).unwrap())
                            .unwrap()
                            .next()
                            .unwrap(),
                        _ => Message::Hello(Hello::new(rng.bytes::<16>())),
                    };
                    let counter = if matches!(msg, Message::Hello(_)) {
                        0
                    } else {
                        rng.next_u64() as u32
                    };
                    let n = encode_signed(&msg, seq + 1, &key, HOST_TO_PLANNER, counter, &mut buf)
                        .unwrap();
                    buf[..n].to_vec()
                }
                // One of this session's real frames with a bit changed.
                4..=7 => {
                    forged.flipped += 1;
                    let i = rng.below(now_sent.len());
                    flip_a_bit(&mut rng, &now_sent[i])
                }
                // One of this session's real frames again.
                8..=10 => {
                    forged.replayed_now += 1;
                    now_sent[1 + rng.below(now_sent.len() - 1)].clone()
                }
                // The first session's Config transfer (in order) or one of its ticks.
                11..=12 => {
                    if rng.below(2) == 0 {
                        forged.replayed_old += old_config.len();
                        batch.extend(old_config.iter().cloned());
                        continue;
                    }
                    forged.replayed_old += 1;
                    old_ticks[rng.below(old_ticks.len())].clone()
                }
                // The planner's own frames, reflected back to it.
                13..=14 => {
                    forged.reflected += 1;
                    now_received[rng.below(now_received.len())].clone()
                }
                // An old Hello: this session's or the first one's.
                _ => {
                    forged.old_hellos += 1;
                    if rng.below(2) == 0 {
                        old_hello.clone()
                    } else {
                        now_sent[0].clone()
                    }
                }
            };
            batch.push(frame);
        }
        attacker.write_all(&batch.concat()).unwrap();
        // The real host's tick is answered, whatever came before it.
        serve_tick(&mut host, seq, k);
        seq += 1;
    }
    let host_stats = host.stats();
    drop(host);
    drop(attacker);
    let (decoder, auth, server) = planner.join().expect("the planner thread");
    let elapsed = started.elapsed();
    eprintln!(
        "{} forged frames ({forged:?}) around {TICKS} real ticks in {:.2} s; planner decoder \
         {decoder:?}, auth {auth:?}, server {server:?}; host decoder {host_stats:?}",
        forged.total(),
        elapsed.as_secs_f64()
    );

    assert!(forged.total() >= FORGED);
    assert!(forged.random_key > 0 && forged.flipped > 0 && forged.replayed_now > 0);
    assert!(forged.replayed_old > 0 && forged.reflected > 0 && forged.old_hellos > 0);
    // Every forged frame but the old Hellos was dropped and counted, none was answered.
    assert_eq!(
        decoder.errors() as usize,
        forged.total() - forged.old_hellos,
        "{decoder:?}"
    );
    assert_eq!(
        decoder.bad_crc, 0,
        "forgeries have correct CRCs: only authentication drops them"
    );
    assert!(decoder.auth_failed > 0 && decoder.replayed > 0 && decoder.unknown_kind > 0);
    // An old Hello is answered (a HelloAck, a pending session) but never takes over: the
    // planner's sessions in force are the real host's two, and it applied its two Configs.
    assert_eq!(auth.sessions, 2);
    assert_eq!(auth.hellos as usize, 2 + forged.old_hellos);
    assert_eq!(server.configs, 2);
    // Every real tick was answered with its TickOutput, and nothing else was sent but the
    // HelloAcks.
    assert_eq!(server.ticks, 20 + TICKS);
    assert_eq!(server.nacks, 0);
    // The host dropped each HelloAck to an old Hello (no Hello of its own in flight).
    assert_eq!(host_stats.replayed as usize, forged.old_hellos);
    assert_eq!(host_stats.errors(), host_stats.replayed);
}
