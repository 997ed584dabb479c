//! Fuzz target: arbitrary raw frames (tag, seq, payload) given a correct CRC-32C and COBS, so
//! that the fuzzer explores the payload parsers instead of the CRC. Properties: no panic; a
//! decoded message re-encodes, and its encoding is a fixed point (encode ∘ decode ∘ encode =
//! encode; bytes are compared, so NaN payloads count too).
#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::frame::{cobs_encode, cobs_max_len, decode_frame, FRAME_CRC, MAX_RAW_LEN};
use protocol::{encode_frame, MAX_FRAME_LEN};

fuzz_target!(|data: &[u8]| {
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
});
