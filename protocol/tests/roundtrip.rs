//! Round-trip property tests: every message, through the frame encoder and the incremental
//! decoder, fed in arbitrary chunks, comes back equal.
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: small sequence numbers and seeds reduced on purpose"
)]

mod common;

use common::*;
use proptest::prelude::*;
use protocol::*;

/// Feeds `wire` to a fresh decoder in chunks of the given sizes; returns every decoded frame.
fn decode_chunked(
    wire: &[u8],
    chunk_sizes: &[usize],
    mut auth: LinkAuth,
) -> std::vec::Vec<(Header, Message)> {
    let mut d = Decoder::new();
    let mut out = std::vec::Vec::new();
    let mut rest = wire;
    let mut sizes = chunk_sizes.iter().cycle();
    while !rest.is_empty() {
        let n = (*sizes.next().unwrap()).clamp(1, rest.len());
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
                FeedResult::Error { error, .. } => panic!("valid frame rejected: {error}"),
            }
        }
    }
    assert_eq!(d.stats().errors(), 0);
    out
}

fn expected(msg: &Message) -> Message {
    match msg {
        // The wire order of measurements is canonical (by robot, then target).
        Message::TickInput(t) => {
            let mut t = t.clone();
            t.sort_measurements();
            Message::TickInput(t)
        }
        m => m.clone(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn every_message_round_trips_through_frame_and_decoder(
        msg in arb_message(),
        seq in any::<u32>(),
        chunks in proptest::collection::vec(1usize..40, 1..8),
    ) {
        let wire = sender_wire(&msg, seq, 2);
        let n = wire.len();
        prop_assert!(n <= MAX_FRAME_LEN);
        prop_assert_eq!(wire[n - 1], 0);
        prop_assert!(!wire[..n - 1].contains(&0));
        let frames = decode_chunked(&wire[..n], &chunks, receiver_for(&msg, seq));
        prop_assert_eq!(frames.len(), 1);
        let (header, back) = &frames[0];
        prop_assert_eq!(header.seq, seq);
        prop_assert_eq!(header.kind, msg.kind());
        prop_assert_eq!(header.version, PROTOCOL_VERSION);
        prop_assert_eq!(back, &expected(&msg));
    }

    #[test]
    fn tick_input_wire_bytes_do_not_depend_on_measurement_order(
        t in arb_tick_input(),
        seed in any::<u64>(),
    ) {
        let mut shuffled = t.clone();
        // Reverse, then rotate by a seed-dependent amount.
        shuffled.measurements.reverse();
        let len = shuffled.measurements.len();
        if len > 0 {
            shuffled.measurements.rotate_left((seed as usize) % len);
        }
        let a = host_wire(&Message::TickInput(t), 1, 2);
        let b = host_wire(&Message::TickInput(shuffled), 1, 2);
        prop_assert_eq!(a, b);
    }

    #[test]
    fn config_round_trips_through_splitter_and_assembler(config in arb_config(), seq0 in any::<u32>()) {
        // Through real frames, so that the chunks' framing is exercised too.
        let mut wire = std::vec::Vec::new();
        let split = ConfigSplitter::new(&config).unwrap();
        let chunks = usize::from(split.chunk_count());
        prop_assert!((1..=CONFIG_MAX_CHUNKS).contains(&chunks));
        for (i, msg) in split.enumerate() {
            wire.extend(host_wire(&msg, seq0.wrapping_add(i as u32), 2 + i as u32));
        }
        let mut asm = ConfigAssembler::new();
        let mut done = None;
        for (_, msg) in decode_chunked(&wire, &[64], planner_in_session()) {
            prop_assert!(done.is_none(), "config yielded before the last chunk");
            done = asm.handle(&msg).unwrap();
        }
        prop_assert_eq!(done, Some(config));
        prop_assert_eq!(asm.in_progress(), None);
    }

    #[test]
    fn quantised_commands_never_exceed_their_bound(u_max in 0.0f32..40.0, frac in -1.0f32..=1.0) {
        let v = u_max * frac;
        let back = units::mps_from_mm_s(units::mm_s_from_mps(v));
        prop_assert!(back.abs() <= v.abs(), "{} -> {}", v, back);
        prop_assert!(back.abs() <= u_max);
        if u_max < 32.0 {
            prop_assert!((v - back).abs() < 1e-3 + 1e-6 * v.abs());
        }
    }

    #[test]
    fn bearing_round_trip_is_within_half_a_quantum_and_in_range(a in -100.0f32..100.0) {
        let b = Bearing::from_rad(a).to_rad();
        prop_assert!(b > -core::f32::consts::PI && b <= core::f32::consts::PI);
        let w = units::wrap_angle(a);
        let mut d = (b - w).abs();
        d = d.min(2.0 * core::f32::consts::PI - d);
        prop_assert!(d <= 0.5 * units::BEARING_QUANTUM_RAD + 2e-5, "{} -> {} ({})", a, b, w);
    }
}

#[test]
fn a_full_config_needs_several_chunks_and_reassembles() {
    let config = full_config();
    let split = ConfigSplitter::new(&config).unwrap();
    assert!(split.chunk_count() >= 2, "{} chunks", split.chunk_count());
    let mut asm = ConfigAssembler::new();
    let mut out = None;
    for msg in split {
        out = asm.handle(&msg).unwrap();
    }
    assert_eq!(out, Some(config));
}
