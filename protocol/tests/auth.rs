//! Authentication (SPEC.md §4.1): every kind of bad frame is rejected and counted under its
//! own counter, and the session rules hold (a replayed Hello never replaces the session in
//! force; a frame of an earlier session is worthless).
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: small indices; the PRNG's output is reduced on purpose"
)]

mod common;

use common::*;
use protocol::auth::{FrameKey, HOST_TO_PLANNER, PLANNER_TO_HOST, REPLAY_WINDOW};
use protocol::*;

/// Feeds one frame; returns what the decoder made of it.
fn judge(
    d: &mut Decoder,
    auth: &mut LinkAuth,
    wire: &[u8],
) -> Result<(Header, Message), DecodeError> {
    match d.feed(wire, auth) {
        FeedResult::Frame {
            header,
            message,
            remaining,
        } => {
            assert!(remaining.is_empty());
            Ok((header, message))
        }
        FeedResult::Error { error, remaining } => {
            assert!(remaining.is_empty());
            Err(error)
        }
        FeedResult::Consumed => panic!("no frame ended"),
    }
}

fn tick() -> Message {
    Message::TickInput(sample_tick_input())
}

fn signed(msg: &Message, seq: u32, key: &FrameKey, link: u8, counter: u32) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_signed(msg, seq, key, link, counter, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// Re-encodes wire bytes after `edit` changed the raw frame, with a correct CRC, so that only
/// the authentication can tell.
fn tampered(wire: &[u8], edit: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut b = wire.to_vec();
    let n = b.len() - 1;
    let raw_len = frame::cobs_decode_in_place(&mut b[..n]).unwrap();
    let mut raw = b[..raw_len - 4].to_vec();
    edit(&mut raw);
    let crc = frame::FRAME_CRC.checksum(&raw).to_le_bytes();
    raw.extend_from_slice(&crc);
    let mut out = vec![0u8; frame::cobs_max_len(raw.len()) + 1];
    let m = frame::cobs_encode(&raw, &mut out).unwrap();
    out.truncate(m);
    out.push(0);
    out
}

#[test]
fn each_kind_of_forgery_is_rejected_and_counted() {
    let mut d = Decoder::new();
    let mut p = planner_in_session();
    let good = host_wire(&tick(), 10, 5);
    assert!(judge(&mut d, &mut p, &good).is_ok());

    // A wrong tag: one bit of the tag flipped, CRC fixed.
    let bad_tag = tampered(&host_wire(&tick(), 11, 6), |raw| {
        let last = raw.len() - 1;
        raw[last] ^= 1;
    });
    assert_eq!(
        judge(&mut d, &mut p, &bad_tag),
        Err(DecodeError::AuthFailed)
    );
    // A tampered body: a byte of the TickInput changed, CRC fixed.
    let bad_body = tampered(&host_wire(&tick(), 12, 7), |raw| raw[5] ^= 0x40);
    assert!(matches!(
        judge(&mut d, &mut p, &bad_body),
        Err(DecodeError::AuthFailed | DecodeError::Malformed)
    ));
    // A wrong key.
    let other = FrameKey::new(&Key([0x77; 32]));
    let wrong_key = signed(&tick(), 13, &other, HOST_TO_PLANNER, 8);
    assert_eq!(
        judge(&mut d, &mut p, &wrong_key),
        Err(DecodeError::AuthFailed)
    );
    // The team key instead of the session key (only a Hello goes under it).
    let team = signed(&tick(), 14, &FrameKey::new(&TEAM), HOST_TO_PLANNER, 9);
    assert_eq!(judge(&mut d, &mut p, &team), Err(DecodeError::AuthFailed));
    // Reflected: the planner's own frame (right key, planner → host) fed back to it; and the
    // same with the direction byte rewritten (the tag then fails).
    let reflected = signed(&tick(), 15, &session_key(), PLANNER_TO_HOST, 10);
    assert_eq!(
        judge(&mut d, &mut p, &reflected),
        Err(DecodeError::AuthFailed)
    );
    let redirected = tampered(&reflected, |raw| {
        let at = raw.len() - 8 - 2;
        raw[at] = HOST_TO_PLANNER;
    });
    assert_eq!(
        judge(&mut d, &mut p, &redirected),
        Err(DecodeError::AuthFailed)
    );
    // Replayed: the good frame again.
    assert_eq!(judge(&mut d, &mut p, &good), Err(DecodeError::Replayed));
    // Out of the window: counter 200 accepted, then 200 − 64 (never seen, but too old).
    assert!(judge(&mut d, &mut p, &host_wire(&tick(), 16, 200)).is_ok());
    let old = host_wire(&tick(), 17, 200 - REPLAY_WINDOW);
    assert_eq!(judge(&mut d, &mut p, &old), Err(DecodeError::Replayed));
    // Inside the window and unseen: accepted once.
    let late = host_wire(&tick(), 18, 200 - REPLAY_WINDOW + 1);
    assert!(judge(&mut d, &mut p, &late).is_ok());
    assert_eq!(judge(&mut d, &mut p, &late), Err(DecodeError::Replayed));

    let s = d.stats();
    assert_eq!(s.frames_ok, 3);
    assert_eq!(s.replayed, 3);
    assert_eq!(s.auth_failed + s.malformed, 6);
    assert!(s.auth_failed >= 5);
    assert_eq!(s.bad_crc, 0);
}

#[test]
fn line_noise_stays_bad_crc_not_auth_failed() {
    let mut d = Decoder::new();
    let mut p = planner_in_session();
    let mut w = host_wire(&tick(), 10, 5);
    w[7] ^= 0x04;
    assert_eq!(judge(&mut d, &mut p, &w), Err(DecodeError::BadCrc));
    assert_eq!(d.stats().auth_failed, 0);
}

/// The planner's answer to a Hello: a HelloAck with its nonce, sealed (pending session).
fn answer_hello(p: &mut LinkAuth, hello: &[u8], entropy: u64) -> Vec<u8> {
    let mut d = Decoder::new();
    let (h, m) = judge(&mut d, p, hello).unwrap();
    let Message::Hello(hello) = m else { panic!() };
    let ack = Message::HelloAck(HelloAck {
        protocol_version: PROTOCOL_VERSION,
        capacities: Capacities::THIS,
        features: Features::ALL,
        nonce_p: p.planner_nonce(entropy, &hello.nonce_h),
    });
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(&ack, h.seq, p, &mut buf).unwrap();
    buf[..n].to_vec()
}

#[test]
fn a_replayed_hello_costs_a_hello_ack_not_the_session() {
    let mut d = Decoder::new();
    let mut p = planner_in_session();
    let old_hello = host_wire(&Message::Hello(Hello::new(NONCE_H)), 1, 0);
    // The attacker replays the Hello of this session: the planner answers (a new nonce, a new
    // pending key) ...
    let ack = answer_hello(&mut p, &old_hello, 99);
    let (_, Message::HelloAck(a), _) = parse(&ack) else {
        panic!()
    };
    assert_ne!(a.nonce_p, NONCE_P, "a fresh planner nonce");
    // ... and the real host's session goes on.
    assert!(judge(&mut d, &mut p, &host_wire(&tick(), 20, 2)).is_ok());
    // The frames captured in it stay replays.
    assert_eq!(
        judge(&mut d, &mut p, &host_wire(&tick(), 20, 2)),
        Err(DecodeError::Replayed)
    );
    assert_eq!(p.stats().sessions, 1);
}

#[test]
fn a_new_session_is_promoted_by_its_first_frame_and_the_old_ones_frames_die() {
    let mut d = Decoder::new();
    let mut host = host_in_session();
    let mut p = planner_in_session();
    let mut buf = [0u8; MAX_FRAME_LEN];
    // Captured in the first session: a Config transfer and a tick.
    let old: Vec<Vec<u8>> = ConfigSplitter::new(&sample_config())
        .unwrap()
        .chain([tick()])
        .enumerate()
        .map(|(i, m)| {
            let n = encode_frame(&m, 100 + i as u32, &mut host, &mut buf).unwrap();
            buf[..n].to_vec()
        })
        .collect();
    for w in &old {
        assert!(judge(&mut d, &mut p, w).is_ok());
    }
    // The host sets up a second session.
    let n = encode_frame(
        &Message::Hello(Hello::new([0x33; 16])),
        200,
        &mut host,
        &mut buf,
    )
    .unwrap();
    let hello2 = buf[..n].to_vec();
    let ack = answer_hello(&mut p, &hello2, 7);
    assert!(judge(&mut Decoder::new(), &mut host, &ack).is_ok());
    assert_eq!(host.stats().sessions, 2);
    // The host's first frame of the new session promotes it at the planner.
    let n = encode_frame(&tick(), 201, &mut host, &mut buf).unwrap();
    assert!(judge(&mut d, &mut p, &buf[..n]).is_ok());
    assert_eq!(p.stats().sessions, 2);
    // Every frame of the first session, the Config transfer included, is now refused.
    for w in &old {
        assert_eq!(judge(&mut d, &mut p, w), Err(DecodeError::AuthFailed));
    }
    // And a replayed old Hello, answered, does not bring the old session back: its frames
    // still fail (the planner's nonce is new).
    let _ = answer_hello(
        &mut p,
        &host_wire(&Message::Hello(Hello::new(NONCE_H)), 1, 0),
        8,
    );
    for w in &old {
        assert_eq!(judge(&mut d, &mut p, w), Err(DecodeError::AuthFailed));
    }
}

#[test]
fn the_host_takes_one_hello_ack_per_hello_and_only_the_latest() {
    let mut host = LinkAuth::new(Role::Host, &TEAM);
    let mut p = LinkAuth::new(Role::Planner, &TEAM);
    let mut buf = [0u8; MAX_FRAME_LEN];
    // One handshake, two attempts: the same host nonce, new seqs (what hil-sim does).
    let mut hello = |host: &mut LinkAuth, seq: u32| {
        let n = encode_frame(&Message::Hello(Hello::new([4; 16])), seq, host, &mut buf).unwrap();
        buf[..n].to_vec()
    };
    let h1 = hello(&mut host, 1);
    let h2 = hello(&mut host, 2);
    let a1 = answer_hello(&mut p, &h1, 1);
    let a2 = answer_hello(&mut p, &h2, 2);
    let mut d = Decoder::new();
    // The answer to the first Hello is genuine but no longer awaited.
    assert_eq!(judge(&mut d, &mut host, &a1), Err(DecodeError::Replayed));
    assert!(judge(&mut d, &mut host, &a2).is_ok());
    // Replayed afterwards, the answer is refused: the session's counters are not reset.
    assert_eq!(judge(&mut d, &mut host, &a2), Err(DecodeError::Replayed));
    // A forged HelloAck (wrong key) is refused outright.
    let n = encode_frame(&Message::Hello(Hello::new([3; 16])), 3, &mut host, &mut buf).unwrap();
    let _ = n;
    let ack = Message::HelloAck(HelloAck {
        protocol_version: PROTOCOL_VERSION,
        capacities: Capacities::THIS,
        features: Features::ALL,
        nonce_p: [9; 16],
    });
    let forged = signed(&ack, 3, &FrameKey::new(&Key([1; 32])), PLANNER_TO_HOST, 0);
    assert_eq!(
        judge(&mut d, &mut host, &forged),
        Err(DecodeError::AuthFailed)
    );
    assert_eq!(host.stats().sessions, 1);
}

#[test]
fn a_hello_under_another_team_key_is_refused() {
    let mut p = LinkAuth::new(Role::Planner, &TEAM);
    let other = FrameKey::new(&Key([0x01; 32]));
    let hello = signed(
        &Message::Hello(Hello::new([5; 16])),
        1,
        &other,
        HOST_TO_PLANNER,
        0,
    );
    let mut d = Decoder::new();
    assert_eq!(judge(&mut d, &mut p, &hello), Err(DecodeError::AuthFailed));
    // And under the right key but a counter other than 0.
    let team = FrameKey::new(&TEAM);
    let hello = signed(
        &Message::Hello(Hello::new([5; 16])),
        1,
        &team,
        HOST_TO_PLANNER,
        1,
    );
    assert_eq!(judge(&mut d, &mut p, &hello), Err(DecodeError::AuthFailed));
    assert_eq!(d.stats().auth_failed, 2);
}

#[test]
fn the_hmac_is_the_hmac_crates_on_every_length_around_the_block_boundaries() {
    use hmac::{KeyInit, Mac};
    let mut x = 0x1234_5678_9abc_def0u64;
    let mut byte = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x as u8
    };
    for len in 0..300usize {
        let key: [u8; 32] = core::array::from_fn(|_| byte());
        let msg: Vec<u8> = (0..len).map(|_| byte()).collect();
        let mut reference = hmac::Hmac::<sha2::Sha256>::new_from_slice(&key).unwrap();
        reference.update(&msg);
        let want: [u8; 32] = reference.finalize().into_bytes().into();
        assert_eq!(auth::hmac_sha256(&key, &msg), want, "length {len}");
        // The frame tag is the first 8 bytes of HMAC(key, "vigil-v4" ‖ msg).
        let mut reference = hmac::Hmac::<sha2::Sha256>::new_from_slice(&key).unwrap();
        reference.update(b"vigil-v4");
        reference.update(&msg);
        let full = reference.finalize().into_bytes();
        assert_eq!(
            FrameKey::new(&Key(key)).tag(&msg)[..],
            full[..8],
            "length {len}"
        );
    }
}

#[test]
fn a_kind_the_receiver_never_receives_is_unknown_before_its_body_is_read() {
    let mut d = Decoder::new();
    let mut p = planner_in_session();
    let out = Message::TickOutput(sample_tick_output());
    // A TickOutput, correctly signed in the host's direction, is still not for the planner.
    let w = host_wire(&out, 5, 9);
    assert_eq!(judge(&mut d, &mut p, &w), Err(DecodeError::UnknownKind(5)));
    let mut h = host_in_session();
    let w = host_wire(&tick(), 6, 10);
    assert_eq!(
        judge(&mut Decoder::new(), &mut h, &w),
        Err(DecodeError::UnknownKind(4))
    );
}
