//! The properties the protocol's fuzz targets check, one function per target.
//!
//! One source of truth: the cargo-fuzz targets in `protocol/fuzz/fuzz_targets/` call these on
//! the fuzzer's bytes, and `protocol/tests/fuzz_props.rs` calls them on proptest's bytes in the
//! default test suite. Each function panics exactly when its property
//! fails; it returns normally on any input that upholds it. See `docs/FUZZING.md`.

use protocol::frame::{cobs_encode, cobs_max_len, decode_frame, FRAME_CRC, MAX_RAW_LEN};
use protocol::{encode_frame, ConfigAssembler, Decoder, FeedResult, MAX_FRAME_LEN};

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
    let mut assembler = ConfigAssembler::new();
    for piece in stream.chunks(chunk) {
        let mut pending = piece;
        loop {
            match decoder.feed(pending) {
                FeedResult::Consumed => break,
                FeedResult::Error { remaining, .. } => pending = remaining,
                FeedResult::Frame {
                    header,
                    message,
                    remaining,
                } => {
                    let _ = assembler.handle(&message);
                    let mut buf = [0u8; MAX_FRAME_LEN];
                    let n = encode_frame(&message, header.seq, &mut buf)
                        .expect("a decoded message re-encodes");
                    let mut check = Decoder::new();
                    match check.feed(&buf[..n]) {
                        FeedResult::Frame {
                            message: m2,
                            header: h2,
                            ..
                        } => {
                            assert_eq!(h2, header);
                            let mut again = [0u8; MAX_FRAME_LEN];
                            let n2 = encode_frame(&m2, h2.seq, &mut again).expect("re-encodes");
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

/// Target `payload`: arbitrary raw frames (tag ‖ seq ‖ payload) given a correct CRC-32C and
/// COBS, so that the fuzzer explores the payload parsers instead of the CRC.
///
/// Input: the raw frame without its CRC. Properties: no panic; a decoded message re-encodes,
/// and its encoding is a fixed point (encode ∘ decode ∘ encode = encode; bytes are compared, so
/// NaN payloads count too).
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
    if let Ok((header, message)) = decode_frame(&mut cobs[..n]) {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let m = encode_frame(&message, header.seq, &mut buf).expect("a decoded message re-encodes");
        let first = buf;
        let (h2, m2) = decode_frame(&mut buf[..m - 1]).expect("re-encoded frame decodes");
        assert_eq!(h2, header);
        let mut again = [0u8; MAX_FRAME_LEN];
        let m3 = encode_frame(&m2, h2.seq, &mut again).expect("re-encodes");
        assert_eq!(&again[..m3], &first[..m]);
    }
}
