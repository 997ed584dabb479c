//! Proptest equivalents of the protocol's fuzz targets `decoder` and `payload`
//! (protocol/fuzz, docs/FUZZING.md), in the default test suite.
//!
//! The properties are not restated here: this file calls the fuzz targets' own functions,
//! `vigil_test_support::protocol_fuzz::{check_decoder, check_payload}`, on proptest's bytes.
//! `roundtrip.rs` already checks that valid frames come back equal; here the input is what the
//! fuzzer feeds: streams of frames of every kind with bytes flipped, garbage in between and
//! arbitrary cuts (decoder), and raw frames of every kind with their tag, sequence number or
//! payload altered and the CRC made valid again (payload). It also checks that the seed corpus
//! in `fuzz/seeds/` is the one [`seeds`] generates (`VIGIL_WRITE_SEEDS=1` rewrites it) and
//! runs every file there, seeds and regression inputs alike, through its target's check.
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: small sequence numbers"
)]

mod common;

use common::*;
use proptest::collection::vec;
use proptest::prelude::*;
use protocol::frame::cobs_decode_in_place;
use protocol::*;
use vigil_test_support::protocol_fuzz as props;
use vigil_test_support::seeds::check_seed_corpora;

/// A message's raw frame without its CRC (tag ‖ seq ‖ payload ‖ auth trailer): a `payload`
/// input.
fn raw_body(msg: &Message, seq: u32) -> Vec<u8> {
    let mut buf = sender_wire(msg, seq, 2);
    let n = buf.len();
    let raw = cobs_decode_in_place(&mut buf[..n - 1]).unwrap();
    buf[..raw - 4].to_vec()
}

/// Messages' frames back to back: a `decoder` stream.
fn stream(msgs: &[Message]) -> Vec<u8> {
    let mut out = Vec::new();
    for (i, m) in msgs.iter().enumerate() {
        out.extend(host_wire(m, i as u32 * 1000, 2 + i as u32));
    }
    out
}

// ---- seeds ----------------------------------------------------------------------------------

/// The generated seed corpus: (target, file name, bytes).
fn seeds() -> Vec<(&'static str, String, Vec<u8>)> {
    let msgs = sample_messages();
    let mut out = Vec::new();
    // Every sample frame in one stream, in 7-byte and in 64-byte reads; and a whole Config
    // transfer at capacity (several chunks).
    for cut in [6u8, 63] {
        let mut bytes = vec![cut];
        bytes.extend(stream(&msgs));
        out.push(("decoder", format!("samples-cut{}", cut + 1), bytes));
    }
    let transfer: Vec<Message> = ConfigSplitter::new(&full_config()).unwrap().collect();
    let mut bytes = vec![31];
    bytes.extend(stream(&transfer));
    out.push(("decoder", "full-config-transfer".into(), bytes));
    for m in &msgs {
        let name = format!("{:?}", m.kind()).to_lowercase();
        out.push(("payload", name, raw_body(m, 300)));
    }
    out
}

#[test]
fn fuzz_seeds_are_current_and_every_seed_upholds_its_property() {
    check_seed_corpora(
        env!("CARGO_MANIFEST_DIR"),
        seeds(),
        &[
            ("decoder", props::check_decoder),
            ("payload", props::check_payload),
        ],
        "protocol",
    );
}

// ---- strategies -----------------------------------------------------------------------------

/// Byte edits: (position, XOR mask) flips and (position, bytes) insertions.
type Edits = (Vec<(usize, u8)>, Vec<(usize, Vec<u8>)>);

fn arb_edits(flips: usize, inserts: usize) -> impl Strategy<Value = Edits> {
    (
        vec((any::<usize>(), 1u8..=255), 0..=flips),
        vec((any::<usize>(), vec(any::<u8>(), 1..40)), 0..=inserts),
    )
}

fn apply(bytes: &mut Vec<u8>, (flips, inserts): &Edits) {
    for (at, junk) in inserts {
        let at = at % (bytes.len() + 1);
        bytes.splice(at..at, junk.iter().copied());
    }
    if !bytes.is_empty() {
        let n = bytes.len();
        for &(at, x) in flips {
            bytes[at % n] ^= x;
        }
    }
}

/// A decoder input: a cut byte, then frames of any kind with some bytes flipped and garbage
/// inserted (a flip inside a frame breaks its CRC or its COBS; one on a delimiter merges or
/// splits frames).
fn arb_decoder_input() -> impl Strategy<Value = Vec<u8>> {
    (any::<u8>(), vec(arb_message(), 0..6), arb_edits(3, 2)).prop_map(|(cut, msgs, edits)| {
        let mut bytes = stream(&msgs);
        apply(&mut bytes, &edits);
        bytes.insert(0, cut);
        bytes
    })
}

/// A payload input: a raw frame of any kind (the CRC is added by the check) with its tag
/// possibly replaced, some bytes flipped or inserted, and possibly cut short.
fn arb_payload_input() -> impl Strategy<Value = Vec<u8>> {
    (
        arb_message(),
        any::<u32>(),
        proptest::option::weighted(0.2, any::<u8>()),
        arb_edits(2, 1),
        proptest::option::weighted(0.2, any::<usize>()),
    )
        .prop_map(|(msg, seq, tag, edits, cut)| {
            let mut bytes = raw_body(&msg, seq);
            if let Some(t) = tag {
                bytes[0] = t;
            }
            // Half the cases keep the frame intact: they reach the re-encoding checks.
            if seq % 2 == 0 {
                apply(&mut bytes, &edits);
            }
            if let Some(c) = cut {
                bytes.truncate(c % (bytes.len() + 1));
            }
            bytes
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16384))]

    #[test]
    fn decoder_fuzz_property_holds_on_corrupted_streams(bytes in arb_decoder_input()) {
        props::check_decoder(&bytes);
    }

    #[test]
    fn payload_fuzz_property_holds_on_altered_frames(bytes in arb_payload_input()) {
        props::check_payload(&bytes);
    }

    #[test]
    fn decoder_and_payload_fuzz_properties_hold_on_raw_bytes(bytes in vec(any::<u8>(), 0..1200)) {
        props::check_decoder(&bytes);
        props::check_payload(&bytes);
    }
}
