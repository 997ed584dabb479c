//! The properties the protocol's fuzz targets check, one function per target.
//!
//! One source of truth: the cargo-fuzz targets in `protocol/fuzz/fuzz_targets/` call these on
//! the fuzzer's bytes, and `protocol/tests/fuzz_props.rs` calls them on proptest's bytes in the
//! default test suite. Each function panics exactly when its property
//! fails; it returns normally on any input that upholds it. See `docs/FUZZING.md`.

use protocol::auth::FrameKey;
use protocol::frame::{cobs_encode, cobs_max_len, parse_frame, FRAME_CRC, MAX_RAW_LEN};
use protocol::{
    encode_signed, ConfigAssembler, Decoder, FeedResult, Key, LinkAuth, Role, MAX_FRAME_LEN,
};

/// Decodes a frame with a planner's insecure-key auth (a Hello under the all-zero key passes;
/// what passes is re-encoded under that key).
fn insecure_planner() -> LinkAuth {
    LinkAuth::new(Role::Planner, &Key::INSECURE)
}

/// Target `decoder`: arbitrary bytes, cut in arbitrary chunks, into the incremental decoder and
/// the Config assembler.
///
/// Input: `data[0]` picks the chunk length (1..=64, as a UART or a pty read would cut the
/// stream); the rest is the byte stream. Properties: no panic; every decoded frame re-encodes,
/// and the re-encoding decodes to the same header and re-encodes to the same bytes.
pub fn check_decoder(data: &[u8]) {
    let Some((&cut, stream)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(cut % 64) + 1;
    let mut decoder = Decoder::new();
    let mut auth = insecure_planner();
    let key = FrameKey::new(&Key::INSECURE);
    let mut assembler = ConfigAssembler::new();
    for piece in stream.chunks(chunk) {
        let mut pending = piece;
        loop {
            match decoder.feed(pending, &mut auth) {
                FeedResult::Consumed => break,
                FeedResult::Error { remaining, .. } => pending = remaining,
                FeedResult::Frame {
                    header,
                    message,
                    remaining,
                } => {
                    let _ = assembler.handle(&message);
                    let mut buf = [0u8; MAX_FRAME_LEN];
                    let n = encode_signed(&message, header.seq, &key, 0, 0, &mut buf)
                        .expect("a decoded message re-encodes");
                    let mut check = Decoder::new();
                    match check.feed(&buf[..n], &mut insecure_planner()) {
                        FeedResult::Frame {
                            message: m2,
                            header: h2,
                            ..
                        } => {
                            assert_eq!(h2, header);
                            let mut again = [0u8; MAX_FRAME_LEN];
                            let n2 = encode_signed(&m2, h2.seq, &key, 0, 0, &mut again)
                                .expect("re-encodes");
                            assert_eq!(&again[..n2], &buf[..n]);
                        }
                        other => panic!("re-encoded frame does not decode: {other:?}"),
                    }
                    pending = remaining;
                }
            }
        }
    }
}

/// Target `payload`: arbitrary raw frames (tag ‖ seq ‖ payload ‖ auth trailer) given a correct
/// CRC-32C and COBS, so that the fuzzer explores the payload and trailer parsers instead of the
/// CRC; they are parsed without authentication (`parse_frame`: a fuzzer cannot forge tags).
///
/// Input: the raw frame without its CRC. Properties: no panic; a parsed message re-encodes
/// (under the insecure key, with its trailer's direction and counter), and that encoding is a
/// fixed point (encode ∘ parse ∘ encode = encode; bytes are compared, so NaN payloads count
/// too).
pub fn check_payload(data: &[u8]) {
    if data.len() + 4 > MAX_RAW_LEN {
        return;
    }
    let mut raw = [0u8; MAX_RAW_LEN];
    raw[..data.len()].copy_from_slice(data);
    let crc = FRAME_CRC.checksum(data).to_le_bytes();
    raw[data.len()..data.len() + 4].copy_from_slice(&crc);
    let mut cobs = [0u8; cobs_max_len(MAX_RAW_LEN)];
    let n = cobs_encode(&raw[..data.len() + 4], &mut cobs).expect("COBS buffer is large enough");
    let key = FrameKey::new(&Key::INSECURE);
    if let Ok(f) = parse_frame(&mut cobs[..n]) {
        let (header, message, t) = (f.header, f.message, f.trailer);
        let mut buf = [0u8; MAX_FRAME_LEN];
        let m = encode_signed(&message, header.seq, &key, t.link_id, t.counter, &mut buf)
            .expect("a decoded message re-encodes");
        let first = buf;
        let f2 = parse_frame(&mut buf[..m - 1]).expect("re-encoded frame decodes");
        assert_eq!(f2.header, header);
        assert_eq!(
            (f2.trailer.link_id, f2.trailer.counter),
            (t.link_id, t.counter)
        );
        let mut again = [0u8; MAX_FRAME_LEN];
        let m3 = encode_signed(
            &f2.message,
            header.seq,
            &key,
            t.link_id,
            t.counter,
            &mut again,
        )
        .expect("re-encodes");
        assert_eq!(&again[..m3], &first[..m]);
    }
}
