//! Frame layer: header, CRC-32C and COBS around one message payload.
//!
//! ```text
//! raw   = tag (version << 4 | kind) ‖ seq (varint u32) ‖ payload ‖ crc32c(tag‖seq‖payload) LE
//! wire  = COBS(raw) ‖ 0x00
//! ```
//!
//! [`encode_frame`] builds the wire bytes of one message; [`decode_frame`] checks and parses the
//! COBS bytes of one frame (delimiter stripped). The incremental [`crate::Decoder`] finds the
//! frame boundaries in a byte stream and calls [`decode_frame`].
//!
//! Panic contract: no function here panics, whatever the input; each does work bounded by the
//! length of its input (at most [`MAX_FRAME_LEN`] bytes for a decodable frame).

use crc::{Crc, CRC_32_ISCSI};

use crate::message::{Kind, Message, TickInputError};
use crate::PROTOCOL_VERSION;

/// The frame check: CRC-32C (Castagnoli, as in iSCSI): polynomial 0x1EDC6F41, init 0xFFFFFFFF,
/// reflected in and out, xorout 0xFFFFFFFF, check value ("123456789") 0xE3069283.
pub const FRAME_CRC: Crc<u32> = Crc::<u32>::new(&CRC_32_ISCSI);

/// Bytes of the CRC at the end of a raw frame.
pub const CRC_LEN: usize = 4;
/// Longest header: the tag byte and a 5-byte varint u32.
pub const MAX_HEADER_LEN: usize = 1 + 5;
/// Shortest raw frame: tag, 1-byte seq, empty payload, CRC.
pub const MIN_RAW_LEN: usize = 1 + 1 + CRC_LEN;

const fn max_payload_len() -> usize {
    let mut max = 0;
    let mut i = 0;
    while i < Kind::ALL.len() {
        let n = Kind::ALL[i].max_payload_len();
        if n > max {
            max = n;
        }
        i += 1;
    }
    max
}

/// Largest payload of any message, from the types' postcard `MaxSize`.
pub const MAX_PAYLOAD_LEN: usize = max_payload_len();
/// Largest raw (pre-COBS) frame.
pub const MAX_RAW_LEN: usize = MAX_HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN;

/// Upper bound of the COBS encoding of `n` bytes: one code byte per started block of 254.
pub const fn cobs_max_len(n: usize) -> usize {
    n + n / 254 + 1
}

/// Largest frame on the wire, delimiter included.
pub const MAX_FRAME_LEN: usize = cobs_max_len(MAX_RAW_LEN) + 1;

const _: () = assert!(MAX_FRAME_LEN <= 1024, "a frame must fit in 1 KiB");

/// A frame header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Header {
    /// Protocol version (high nibble of the tag byte).
    pub version: u8,
    /// Message kind (low nibble of the tag byte).
    pub kind: Kind,
    /// Sequence number. A TickOutput or Nack echoes the sequence number of the frame it
    /// answers; every other frame carries the sender's own counter.
    pub seq: u32,
}

/// Why a frame could not be decoded. Every variant is counted in [`crate::DecoderStats`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DecodeError {
    /// The CRC does not match: line noise or a forged frame.
    BadCrc,
    /// More bytes than [`MAX_FRAME_LEN`] before a delimiter.
    Oversize,
    /// A CRC-valid frame of an unknown kind (code given).
    UnknownKind(u8),
    /// A CRC-valid frame of another protocol version (version given).
    BadVersion(u8),
    /// Bad COBS, too short, or a payload that does not parse exactly.
    Malformed,
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeError::BadCrc => f.write_str("frame CRC mismatch"),
            DecodeError::Oversize => write!(f, "frame longer than {MAX_FRAME_LEN} bytes"),
            DecodeError::UnknownKind(k) => write!(f, "unknown message kind {k}"),
            DecodeError::BadVersion(v) => {
                write!(f, "protocol version {v}, expected {PROTOCOL_VERSION}")
            }
            DecodeError::Malformed => f.write_str("malformed frame"),
        }
    }
}

impl core::error::Error for DecodeError {}

/// Why a message could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EncodeError {
    /// The output buffer is too small; [`MAX_FRAME_LEN`] always suffices.
    BufferTooSmall,
    /// The TickInput is inconsistent.
    InvalidTickInput(TickInputError),
    /// The serialiser refused the message (cannot happen for the types of this crate; kept so
    /// that no error is swallowed).
    Serialize,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::BufferTooSmall => f.write_str("output buffer too small"),
            EncodeError::InvalidTickInput(e) => write!(f, "invalid TickInput: {e}"),
            EncodeError::Serialize => f.write_str("serialisation failed"),
        }
    }
}

impl core::error::Error for EncodeError {}

/// Encodes `msg` with sequence number `seq` into `out` as one complete wire frame (COBS bytes
/// and the 0x00 delimiter). Returns the number of bytes written.
///
/// `out` of [`MAX_FRAME_LEN`] bytes always suffices.
pub fn encode_frame(msg: &Message, seq: u32, out: &mut [u8]) -> Result<usize, EncodeError> {
    if let Message::TickInput(t) = msg {
        t.target_masks().map_err(EncodeError::InvalidTickInput)?;
    }
    let mut raw = [0u8; MAX_RAW_LEN];
    let n = write_raw(msg, seq, &mut raw)?;
    let body = raw.get(..n).ok_or(EncodeError::Serialize)?;
    let used = cobs_encode(body, out).ok_or(EncodeError::BufferTooSmall)?;
    let delim = out.get_mut(used).ok_or(EncodeError::BufferTooSmall)?;
    *delim = 0;
    Ok(used + 1)
}

/// Writes tag, seq, payload and CRC into `raw`; returns the length.
fn write_raw(msg: &Message, seq: u32, raw: &mut [u8; MAX_RAW_LEN]) -> Result<usize, EncodeError> {
    raw[0] = (PROTOCOL_VERSION << 4) | msg.kind().code();
    let (_, rest) = raw.split_at_mut(1);
    let seq_len = postcard::to_slice(&seq, rest)
        .map_err(|_| EncodeError::Serialize)?
        .len();
    let head = 1 + seq_len;
    let payload_buf = raw
        .get_mut(head..MAX_RAW_LEN - CRC_LEN)
        .ok_or(EncodeError::Serialize)?;
    let payload_len = msg
        .write_payload(payload_buf)
        .map_err(|_| EncodeError::Serialize)?;
    let n = head + payload_len;
    let crc = FRAME_CRC.checksum(raw.get(..n).ok_or(EncodeError::Serialize)?);
    raw.get_mut(n..n + CRC_LEN)
        .ok_or(EncodeError::Serialize)?
        .copy_from_slice(&crc.to_le_bytes());
    Ok(n + CRC_LEN)
}

/// Decodes the COBS bytes of one frame (without the delimiter), in place, and parses it.
///
/// Order of checks: COBS and minimum length (`Malformed`), CRC (`BadCrc`), version
/// (`BadVersion`), kind (`UnknownKind`), then header and payload (`Malformed`).
pub fn decode_frame(cobs: &mut [u8]) -> Result<(Header, Message), DecodeError> {
    let n = cobs_decode_in_place(cobs).ok_or(DecodeError::Malformed)?;
    let raw = cobs.get(..n).ok_or(DecodeError::Malformed)?;
    if raw.len() < MIN_RAW_LEN {
        return Err(DecodeError::Malformed);
    }
    let (body, crc) = raw.split_at(raw.len() - CRC_LEN);
    let mut crc_bytes = [0u8; CRC_LEN];
    crc_bytes.copy_from_slice(crc);
    if FRAME_CRC.checksum(body) != u32::from_le_bytes(crc_bytes) {
        return Err(DecodeError::BadCrc);
    }
    let (&tag, rest) = body.split_first().ok_or(DecodeError::Malformed)?;
    let version = tag >> 4;
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::BadVersion(version));
    }
    let kind = Kind::from_code(tag & 0x0F).ok_or(DecodeError::UnknownKind(tag & 0x0F))?;
    let (seq, payload) =
        postcard::take_from_bytes::<u32>(rest).map_err(|_| DecodeError::Malformed)?;
    let message = Message::read_payload(kind, payload).map_err(|_| DecodeError::Malformed)?;
    Ok((Header { version, kind, seq }, message))
}

/// COBS-encodes `src` into `dst` (no delimiter). Returns the encoded length, or `None` if
/// `dst` is too small.
pub fn cobs_encode(src: &[u8], dst: &mut [u8]) -> Option<usize> {
    let mut code_at = 0;
    let mut w = 1;
    let mut code: u8 = 1;
    for &b in src {
        if b == 0 {
            *dst.get_mut(code_at)? = code;
            code_at = w;
            w += 1;
            code = 1;
        } else {
            *dst.get_mut(w)? = b;
            w += 1;
            code += 1;
            if code == 0xFF {
                *dst.get_mut(code_at)? = code;
                code_at = w;
                w += 1;
                code = 1;
            }
        }
    }
    *dst.get_mut(code_at)? = code;
    Some(w)
}

/// Decodes COBS in place; returns the decoded length, or `None` on a zero byte or a code that
/// runs past the end.
pub fn cobs_decode_in_place(buf: &mut [u8]) -> Option<usize> {
    let mut r = 0;
    let mut w = 0;
    // Invariant: w < r after reading a code byte, so the copy never overtakes the read.
    while let Some(&code) = buf.get(r) {
        if code == 0 {
            return None;
        }
        r += 1;
        let end = r + usize::from(code) - 1;
        if buf.get(r..end)?.contains(&0) {
            return None;
        }
        buf.copy_within(r..end, w);
        w += end - r;
        r = end;
        if code != 0xFF && r < buf.len() {
            *buf.get_mut(w)? = 0;
            w += 1;
        }
    }
    Some(w)
}

#[cfg(test)]
#[allow(
    clippy::cast_possible_truncation,
    reason = "test data: indices below the capacities"
)]
mod tests {
    use super::*;

    #[test]
    fn crc_check_value_is_crc32c() {
        assert_eq!(FRAME_CRC.checksum(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn cobs_round_trips_blocks_around_254() {
        let mut src = [0u8; 600];
        for len in [0usize, 1, 2, 253, 254, 255, 508, 509, 600] {
            for fill in [0u8, 1, 0x55] {
                for (i, b) in src.iter_mut().enumerate() {
                    *b = if fill == 0x55 && i % 7 == 0 { 0 } else { fill };
                }
                let mut enc = [0u8; cobs_max_len(600)];
                let n = cobs_encode(&src[..len], &mut enc).unwrap();
                assert!(n <= cobs_max_len(len));
                assert!(!enc[..n].contains(&0));
                let m = cobs_decode_in_place(&mut enc[..n]).unwrap();
                assert_eq!(&enc[..m], &src[..len], "len {len} fill {fill}");
            }
        }
    }

    #[test]
    fn cobs_rejects_zero_and_overrun() {
        assert_eq!(cobs_decode_in_place(&mut [0x02, 0x00]), None);
        assert_eq!(cobs_decode_in_place(&mut [0x05, 0x01, 0x02]), None);
    }

    #[test]
    fn encode_frame_reports_small_buffer() {
        let mut out = [0u8; 4];
        assert_eq!(
            encode_frame(&Message::Heartbeat, 1, &mut out),
            Err(EncodeError::BufferTooSmall)
        );
    }

    #[test]
    fn decode_frame_classifies_version_and_kind() {
        let mut out = [0u8; MAX_FRAME_LEN];
        // A heartbeat with its tag rewritten and its CRC recomputed.
        for (tag, want) in [
            (0x37u8, DecodeError::BadVersion(3)),
            (0x4F, DecodeError::UnknownKind(15)),
        ] {
            let mut raw = [tag, 0x05, 0, 0, 0, 0];
            let crc = FRAME_CRC.checksum(&raw[..2]).to_le_bytes();
            raw[2..].copy_from_slice(&crc);
            let n = cobs_encode(&raw, &mut out).unwrap();
            assert_eq!(decode_frame(&mut out[..n]), Err(want));
        }
    }

    #[test]
    fn worst_case_messages_fit_max_frame_len() {
        use crate::message::*;
        use crate::units::Bearing;
        let mut t = TickInput {
            time_ms: u32::MAX,
            ..TickInput::default()
        };
        for r in 0..crate::MAX_ROBOTS as u8 {
            let robot = RobotInput {
                pos_cm: [i32::MIN, i32::MIN],
                vel_mm_s: [i16::MIN, i16::MIN],
                sensor_ok: true,
                link_ok: true,
            };
            t.robots.push(robot).unwrap();
            for target in 0..crate::MAX_TARGETS as u8 {
                let range_cm = u16::MAX;
                let bearing = Bearing(0xFFFF);
                let m = Measurement {
                    robot: r,
                    target,
                    range_cm,
                    bearing,
                };
                t.measurements.push(m).unwrap();
            }
        }
        let mut raw = [0u8; MAX_RAW_LEN];
        let raw_len = write_raw(&Message::TickInput(t.clone()), u32::MAX, &mut raw).unwrap();
        assert_eq!(raw_len, MAX_RAW_LEN, "MaxSize of TickInput is exact");
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&Message::TickInput(t), u32::MAX, &mut out).unwrap();
        assert!(n <= MAX_FRAME_LEN);
        let chunk = ConfigChunk {
            index: u8::MAX,
            data: heapless::Vec::from_slice(&[0u8; crate::CONFIG_CHUNK_LEN]).unwrap(),
        };
        let n = encode_frame(&Message::ConfigChunk(chunk), u32::MAX, &mut out).unwrap();
        assert!(n <= MAX_FRAME_LEN);
    }
}
