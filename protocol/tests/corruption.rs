//! Corruption: 10^6 corrupted frames (bit flips, truncation, insertion, deletion, duplication,
//! garbage between frames), each followed by good frames, fed in random chunks to one decoder.
//!
//! Asserted, for every frame the decoder yields: it is exactly a message that was sent (same
//! header, same content), never anything else; after each corrupted frame, a good frame that
//! follows a delimiter decodes; the decoder never panics. Deterministic: a fixed seed.
#![allow(
    clippy::cast_possible_truncation,
    reason = "the PRNG's output is reduced on purpose"
)]

mod common;

use protocol::*;

use vigil_test_support::splitmix::SplitMix as Rng;

struct Sent {
    header: Header,
    message: Message,
    wire: Vec<u8>,
}

/// A pool frame: sent by the host in the tests' session with counter `counter` (each pool
/// frame its own counter). The decoder judges each fed piece with a fresh copy of the
/// planner's auth (`feed`), so that a pool frame sent again is not a replay: this test is
/// about the framing and the CRC (tests/auth.rs is about replays).
fn sent(msg: Message, seq: u32, counter: u32) -> Sent {
    let wire = common::host_wire(&msg, seq, counter);
    let mut d = Decoder::new();
    let FeedResult::Frame {
        header, message, ..
    } = d.feed(&wire, &mut common::planner_in_session())
    else {
        panic!("pool frame does not decode");
    };
    Sent {
        header,
        message,
        wire,
    }
}

/// A pool of valid frames with distinct sequence numbers.
fn pool() -> Vec<Sent> {
    let mut out = Vec::new();
    let mut seq = 1u32;
    for round in 0..4u32 {
        // The kinds the planner receives (the planner's auth judges them; the planner's own
        // kinds are judged by the host, and their bodies' parsers are exercised by the
        // round-trip and fuzz tests).
        for msg in common::sample_messages()
            .into_iter()
            .filter(|m| m.kind().received_by(Role::Planner))
        {
            out.push(sent(msg, seq.wrapping_mul(1 + round * 40_000), 1 + seq));
            seq += 1;
        }
        let mut t = common::sample_tick_input();
        t.time_ms += round * 100;
        out.push(sent(Message::TickInput(t), 1_000_000 + round, 100 + round));
    }
    out
}

/// One corruption of `wire` (a frame with its delimiter), different from it.
fn corrupt(rng: &mut Rng, wire: &[u8], kind: usize) -> Vec<u8> {
    let mut v = wire.to_vec();
    match kind {
        // Random bit flips, 1 to 8, anywhere (the delimiter included).
        0 => {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(v.len());
                v[i] ^= 1 << rng.below(8);
            }
        }
        // Truncation, with the delimiter kept or lost.
        1 => {
            let body = v.len() - 1;
            v.truncate(rng.below(body));
            if rng.below(2) == 0 {
                v.push(0);
            }
        }
        // Insertion of 1 to 4 random bytes.
        2 => {
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(v.len() + 1);
                v.insert(i, rng.byte());
            }
        }
        // Deletion of 1 to 4 bytes.
        3 => {
            for _ in 0..1 + rng.below(4) {
                if v.len() > 1 {
                    let i = rng.below(v.len());
                    v.remove(i);
                }
            }
        }
        // Duplication of a slice inside the frame.
        4 => {
            let a = rng.below(v.len());
            let b = (a + 1 + rng.below(16)).min(v.len());
            let at = rng.below(v.len() + 1);
            let piece = v[a..b].to_vec();
            v.splice(at..at, piece);
        }
        // Garbage between frames: random bytes, zeros included, before the frame.
        _ => {
            let n = 1 + rng.below(48);
            let garbage: Vec<u8> = (0..n)
                .map(|_| if rng.below(8) == 0 { 0 } else { rng.byte() })
                .collect();
            v.splice(0..0, garbage);
        }
    }
    v
}

std::thread_local! {
    /// The planner's auth in the tests' session, copied for each `feed`.
    static PLANNER: LinkAuth = common::planner_in_session();
}

/// Feeds `bytes` in random chunks; returns the decoded frames.
fn feed(rng: &mut Rng, d: &mut Decoder, bytes: &[u8], out: &mut Vec<(Header, Message)>) {
    let mut auth = PLANNER.with(Clone::clone);
    let mut rest = bytes;
    while !rest.is_empty() {
        let n = (1 + rng.below(64)).min(rest.len());
        let (chunk, tail) = rest.split_at(n);
        rest = tail;
        let mut pending = chunk;
        loop {
            match d.feed(pending, &mut auth) {
                FeedResult::Consumed => break,
                FeedResult::Frame {
                    header,
                    message,
                    remaining,
                } => {
                    out.push((header, message));
                    pending = remaining;
                }
                FeedResult::Error { remaining, .. } => pending = remaining,
            }
        }
    }
}

const CORRUPTED_FRAMES: usize = 1_000_000;

#[test]
fn a_million_corrupted_frames_none_accepted_and_the_next_good_frame_decodes() {
    let start = std::time::Instant::now();
    let pool = pool();
    let mut rng = Rng(0x5EED_C0FF_EE00_0001);
    let mut d = Decoder::new();
    let mut yielded = Vec::new();
    let mut survived = 0usize; // corrupted-looking streams whose original frame still arrived intact
    let mut corrupted_total = 0usize;
    let mut kinds = [0usize; 6];
    let mut frames_total = 0usize;

    while corrupted_total < CORRUPTED_FRAMES {
        let i = rng.below(pool.len());
        let kind = rng.below(6);
        let bad = corrupt(&mut rng, &pool[i].wire, kind);
        if bad == pool[i].wire {
            continue;
        }
        corrupted_total += 1;
        kinds[kind] += 1;
        let g1 = &pool[rng.below(pool.len())];
        let g2 = &pool[rng.below(pool.len())];

        yielded.clear();
        feed(&mut rng, &mut d, &bad, &mut yielded);
        let after_bad = yielded.len();
        feed(&mut rng, &mut d, &g1.wire, &mut yielded);
        let after_g1 = yielded.len();
        feed(&mut rng, &mut d, &g2.wire, &mut yielded);
        frames_total += yielded.len();

        // Nothing but what was sent.
        for (k, (h, m)) in yielded.iter().enumerate() {
            let is = |s: &Sent| *h == s.header && *m == s.message;
            let ok = is(&pool[i]) || (k >= after_bad && (is(g1) || is(g2)));
            assert!(
                ok,
                "accepted a corrupted frame: kind {kind}, pool {i}, bytes {bad:02x?} -> {h:?} {m:?}"
            );
            if k < after_bad {
                survived += 1;
            }
        }
        // The corrupted stream ends at a delimiter: the next good frame must decode.
        if bad.last() == Some(&0) {
            assert!(
                yielded[after_bad..after_g1]
                    .iter()
                    .any(|(h, _)| *h == g1.header),
                "good frame lost after kind {kind} corruption {bad:02x?}"
            );
        }
        // Whatever happened, the one after that decodes.
        let (h, m) = yielded.last().expect("second good frame lost");
        assert!(*h == g2.header && *m == g2.message);
    }
    let stats = d.stats();
    let elapsed = start.elapsed();
    eprintln!(
        "{corrupted_total} corrupted frames in {:.2} s; per kind {kinds:?}; originals surviving \
         intact {survived}; decoder {stats:?}",
        elapsed.as_secs_f64()
    );
    assert!(kinds.iter().all(|&k| k > 100_000));
    assert!(stats.bad_crc > 0 && stats.malformed > 0 && stats.oversize == 0);
    assert_eq!(stats.frames_ok as usize, frames_total);
    assert!(frames_total >= CORRUPTED_FRAMES + CORRUPTED_FRAMES / 2);
}

#[test]
fn garbage_longer_than_a_frame_is_oversize_and_the_next_frame_decodes() {
    let pool = pool();
    let mut rng = Rng(7);
    let mut d = Decoder::new();
    let garbage: Vec<u8> = (0..3 * MAX_FRAME_LEN).map(|_| rng.byte() | 1).collect();
    let mut stream = garbage;
    stream.push(0);
    stream.extend_from_slice(&pool[3].wire);
    let mut out = Vec::new();
    feed(&mut rng, &mut d, &stream, &mut out);
    assert_eq!(d.stats().oversize, 1);
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].0, pool[3].header);
}
