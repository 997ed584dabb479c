//! A length prefix is a u32 varint on every platform (`protocol::wire_len`, SPEC §5.8): a
//! ConfigChunk whose length is zero-padded to 6 bytes is Malformed here as on the 32-bit MCU
//! (before, a 64-bit host accepted it and the firmware dropped it); padded within 5 bytes it is
//! accepted on both.

use protocol::frame::{cobs_encode, parse_frame, FRAME_CRC};
use protocol::{DecodeError, Kind, Message, PROTOCOL_VERSION};

/// The COBS bytes (no delimiter) of a raw frame of `kind`, seq 1, `body`, and an auth trailer
/// (host → planner, counter 1, a tag nobody checks: these are the body parser's tests, so the
/// frame is parsed with `parse_frame`, not authenticated).
fn frame(kind: Kind, body: &[u8]) -> Vec<u8> {
    let mut raw = vec![(PROTOCOL_VERSION << 4) | kind as u8, 1];
    raw.extend_from_slice(body);
    raw.extend_from_slice(&[0, 1, 0, 0, 0, 0, 0, 0, 0, 0]);
    let crc = FRAME_CRC.checksum(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut out = vec![0; raw.len() + raw.len() / 254 + 2];
    let n = cobs_encode(&raw, &mut out).unwrap();
    out.truncate(n);
    out
}

/// A ConfigChunk, index 0, holding the byte 0x2a, with its length 1 written as `len`.
fn chunk(len: &[u8]) -> Vec<u8> {
    let mut body = vec![0];
    body.extend_from_slice(len);
    body.push(0x2a);
    frame(Kind::ConfigChunk, &body)
}

#[test]
fn a_length_wider_than_a_u32_varint_is_malformed_on_every_platform() {
    // Canonical, and padded to 2 and to 5 bytes: the same chunk.
    for len in [&[0x01][..], &[0x81, 0x00], &[0x81, 0x80, 0x80, 0x80, 0x00]] {
        match parse_frame(&mut chunk(len)).map(|f| f.message) {
            Ok(Message::ConfigChunk(c)) => assert_eq!(c.data.as_slice(), [0x2a], "{len:?}"),
            other => panic!("{len:?}: {other:?}"),
        }
    }
    // Padded to 6 and to 10 bytes (a 64-bit usize varint): refused.
    for len in [
        &[0x81, 0x80, 0x80, 0x80, 0x80, 0x00][..],
        &[0x81, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x00],
    ] {
        assert_eq!(
            parse_frame(&mut chunk(len)).unwrap_err(),
            DecodeError::Malformed,
            "{len:?}"
        );
    }
    // A length above the capacity is refused before any element is read.
    assert_eq!(
        parse_frame(&mut chunk(&[0x81, 0x04])).unwrap_err(),
        DecodeError::Malformed
    );
}
