//! Frame layer: header, auth trailer, CRC-32C and COBS around one message payload.
//!
//! ```text
//! signed = tag (version << 4 | kind) ‖ seq (varint u32) ‖ payload ‖ link_id (u8) ‖ counter (varint u32)
//! raw    = signed ‖ mac8 ‖ crc32c(signed ‖ mac8) LE
//! mac8   = HMAC-SHA256(key, "vigil-v4" ‖ signed)[..8]          (crate::auth)
//! wire   = COBS(raw) ‖ 0x00
//! ```
//!
//! [`encode_frame`] builds the wire bytes of one message under a [`LinkAuth`]'s key and
//! counter ([`encode_signed`] under any key, for tests and tools); [`decode_frame`] checks,
//! parses and authenticates the COBS bytes of one frame (delimiter stripped), [`parse_frame`]
//! only checks and parses. The incremental [`crate::Decoder`] finds the frame boundaries in a
//! byte stream and calls [`decode_frame`].
//!
//! Panic contract: no function here panics, whatever the input; each does work bounded by the
//! length of its input (at most [`MAX_FRAME_LEN`] bytes for a decodable frame).

use crc::{Crc, NoTable, CRC_32_ISCSI};

use crate::auth::{
    AuthError, FrameKey, LinkAuth, Role, SealError, Trailer, MAX_TRAILER_LEN, MIN_TRAILER_LEN,
    TAG_LEN,
};
use crate::message::{Kind, Message, TickInputError};
use crate::PROTOCOL_VERSION;

/// The frame check: CRC-32C (Castagnoli, as in iSCSI): polynomial 0x1EDC6F41, init 0xFFFFFFFF,
/// reflected in and out, xorout 0xFFFFFFFF, check value ("123456789") 0xE3069283.
pub const FRAME_CRC: Crc<u32, NoTable> = Crc::<u32, NoTable>::new(&CRC_32_ISCSI);

/// Bytes of the CRC at the end of a raw frame.
pub const CRC_LEN: usize = 4;
/// Longest header: the tag byte and a 5-byte varint u32.
pub const MAX_HEADER_LEN: usize = 1 + 5;
/// Shortest raw frame: tag, 1-byte seq, empty payload, shortest auth trailer, CRC.
pub const MIN_RAW_LEN: usize = 1 + 1 + MIN_TRAILER_LEN + CRC_LEN;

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
pub const MAX_RAW_LEN: usize = MAX_HEADER_LEN + MAX_PAYLOAD_LEN + MAX_TRAILER_LEN + CRC_LEN;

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
    /// Bad COBS, too short, or a payload and trailer that do not parse exactly.
    Malformed,
    /// A CRC-valid frame whose tag does not verify under any key this end holds, or whose
    /// direction is not the peer's: a forgery, a reflection, a frame of another session.
    AuthFailed,
    /// An authentic frame whose counter was seen already or is below the replay window.
    Replayed,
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
            DecodeError::AuthFailed => f.write_str("frame not authenticated"),
            DecodeError::Replayed => f.write_str("frame replayed"),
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
    /// No session to sign with: send a Hello first.
    NoSession,
    /// The session's counter is exhausted: set up a new session (Hello) first.
    CounterExhausted,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::BufferTooSmall => f.write_str("output buffer too small"),
            EncodeError::InvalidTickInput(e) => write!(f, "invalid TickInput: {e}"),
            EncodeError::Serialize => f.write_str("serialisation failed"),
            EncodeError::NoSession => f.write_str("no session: send a Hello first"),
            EncodeError::CounterExhausted => {
                f.write_str("the session's frame counter is exhausted: send a Hello first")
            }
        }
    }
}

impl core::error::Error for EncodeError {}

/// Encodes `msg` with sequence number `seq` into `out` as one complete wire frame (COBS bytes
/// and the 0x00 delimiter), signed with the key and the next counter `auth` chooses
/// ([`LinkAuth::seal`]). Returns the number of bytes written.
///
/// `out` of [`MAX_FRAME_LEN`] bytes always suffices.
pub fn encode_frame(
    msg: &Message,
    seq: u32,
    auth: &mut LinkAuth,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    let seal = auth.seal(seq, msg).map_err(|e| match e {
        SealError::NoSession => EncodeError::NoSession,
        SealError::CounterExhausted => EncodeError::CounterExhausted,
    })?;
    encode_signed(msg, seq, seal.key, seal.link_id, seal.counter, out)
}

/// Encodes `msg` like [`encode_frame`], signed with `key` under direction `link_id` and
/// `counter`, whatever they are: a link uses [`encode_frame`]; this is for tests, golden bytes
/// and tools (an attacker's forgeries are built with it).
pub fn encode_signed(
    msg: &Message,
    seq: u32,
    key: &FrameKey,
    link_id: u8,
    counter: u32,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    if let Message::TickInput(t) = msg {
        t.target_masks().map_err(EncodeError::InvalidTickInput)?;
    }
    let mut raw = [0u8; MAX_RAW_LEN];
    let n = write_raw(msg, seq, key, link_id, counter, &mut raw)?;
    let body = raw.get(..n).ok_or(EncodeError::Serialize)?;
    let used = cobs_encode(body, out).ok_or(EncodeError::BufferTooSmall)?;
    let delim = out.get_mut(used).ok_or(EncodeError::BufferTooSmall)?;
    *delim = 0;
    Ok(used + 1)
}

/// Writes tag, seq, payload, auth trailer and CRC into `raw`; returns the length.
fn write_raw(
    msg: &Message,
    seq: u32,
    key: &FrameKey,
    link_id: u8,
    counter: u32,
    raw: &mut [u8; MAX_RAW_LEN],
) -> Result<usize, EncodeError> {
    raw[0] = (PROTOCOL_VERSION << 4) | msg.kind().code();
    let (_, rest) = raw.split_at_mut(1);
    let seq_len = postcard::to_slice(&seq, rest)
        .map_err(|_| EncodeError::Serialize)?
        .len();
    let head = 1 + seq_len;
    let payload_buf = raw
        .get_mut(head..MAX_RAW_LEN - CRC_LEN - MAX_TRAILER_LEN)
        .ok_or(EncodeError::Serialize)?;
    let payload_len = msg
        .write_payload(payload_buf)
        .map_err(|_| EncodeError::Serialize)?;
    let mut n = head + payload_len;
    *raw.get_mut(n).ok_or(EncodeError::Serialize)? = link_id;
    n += 1;
    let counter_buf = raw.get_mut(n..).ok_or(EncodeError::Serialize)?;
    n += postcard::to_slice(&counter, counter_buf)
        .map_err(|_| EncodeError::Serialize)?
        .len();
    let tag = key.tag(raw.get(..n).ok_or(EncodeError::Serialize)?);
    raw.get_mut(n..n + TAG_LEN)
        .ok_or(EncodeError::Serialize)?
        .copy_from_slice(&tag);
    n += TAG_LEN;
    let crc = FRAME_CRC.checksum(raw.get(..n).ok_or(EncodeError::Serialize)?);
    raw.get_mut(n..n + CRC_LEN)
        .ok_or(EncodeError::Serialize)?
        .copy_from_slice(&crc.to_le_bytes());
    Ok(n + CRC_LEN)
}

/// A frame that passed every check but authentication ([`parse_frame`]).
#[derive(Debug)]
pub struct ParsedFrame<'a> {
    /// Its header.
    pub header: Header,
    /// Its message.
    pub message: Message,
    /// Its auth trailer.
    pub trailer: Trailer,
    /// The bytes its tag covers: tag ‖ seq ‖ body ‖ link_id ‖ counter.
    pub signed: &'a [u8],
}

/// Decodes the COBS bytes of one frame (without the delimiter), in place, parses it and
/// authenticates it with `auth` ([`LinkAuth::open`]).
///
/// Order of checks: COBS and minimum length (`Malformed`), CRC (`BadCrc`), version
/// (`BadVersion`), kind, known and one this end receives (`UnknownKind`), header, payload and
/// trailer (`Malformed`), then the
/// tag and the direction (`AuthFailed`) and the counter (`Replayed`). Parsing before the tag
/// costs nothing in safety (the parser takes any bytes, SPEC.md §3) and lets a HelloAck's
/// nonce name its session key.
pub fn decode_frame(
    cobs: &mut [u8],
    auth: &mut LinkAuth,
) -> Result<(Header, Message), DecodeError> {
    let f = parse(cobs, Some(auth.role()))?;
    auth.open(f.header.seq, &f.message, &f.trailer, f.signed)
        .map_err(|e| match e {
            AuthError::Failed => DecodeError::AuthFailed,
            AuthError::Replayed => DecodeError::Replayed,
        })?;
    Ok((f.header, f.message))
}

/// Decodes the COBS bytes of one frame in place and parses it, without authenticating it
/// (for tests and tools: a link uses [`decode_frame`]).
pub fn parse_frame(cobs: &mut [u8]) -> Result<ParsedFrame<'_>, DecodeError> {
    parse(cobs, None)
}

/// [`parse_frame`]; with a `receiver`, a kind it never receives ([`Kind::received_by`]) is
/// `UnknownKind` before its body is looked at.
fn parse(cobs: &mut [u8], receiver: Option<Role>) -> Result<ParsedFrame<'_>, DecodeError> {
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
    let (signed, tag) = body.split_at(body.len() - TAG_LEN);
    let (&tag_byte, rest) = signed.split_first().ok_or(DecodeError::Malformed)?;
    let version = tag_byte >> 4;
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::BadVersion(version));
    }
    let kind = Kind::from_code(tag_byte & 0x0F)
        .filter(|k| receiver.is_none_or(|r| k.received_by(r)))
        .ok_or(DecodeError::UnknownKind(tag_byte & 0x0F))?;
    let (seq, payload) =
        postcard::take_from_bytes::<u32>(rest).map_err(|_| DecodeError::Malformed)?;
    let (message, trailer) =
        Message::read_payload(kind, payload).map_err(|_| DecodeError::Malformed)?;
    let (&link_id, counter) = trailer.split_first().ok_or(DecodeError::Malformed)?;
    let counter = match postcard::take_from_bytes::<u32>(counter) {
        Ok((c, [])) => c,
        _ => return Err(DecodeError::Malformed),
    };
    let mut mac = [0u8; TAG_LEN];
    mac.copy_from_slice(tag);
    Ok(ParsedFrame {
        header: Header { version, kind, seq },
        message,
        trailer: Trailer {
            link_id,
            counter,
            tag: mac,
        },
        signed,
    })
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
        if end > buf.len() {
            return None;
        }
        // A forward byte copy (w < r, so it never overwrites a byte before reading it) instead
        // of `copy_within`: that is the image's only memmove, 1.5 KB of flash on the MCU for a
        // copy of at most 254 bytes (docs/PERFORMANCE.md, "Firmware under QEMU").
        while r < end {
            let b = *buf.get(r)?;
            if b == 0 {
                return None;
            }
            *buf.get_mut(w)? = b;
            r += 1;
            w += 1;
        }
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

    use crate::auth::{Key, Role, HOST_TO_PLANNER};

    fn key() -> FrameKey {
        FrameKey::new(&Key::INSECURE)
    }

    #[test]
    fn encode_frame_reports_small_buffer() {
        let mut out = [0u8; 4];
        assert_eq!(
            encode_signed(&Message::Heartbeat, 1, &key(), HOST_TO_PLANNER, 1, &mut out),
            Err(EncodeError::BufferTooSmall)
        );
    }

    #[test]
    fn a_host_without_a_session_sends_only_hello() {
        let mut out = [0u8; MAX_FRAME_LEN];
        let mut host = LinkAuth::new(Role::Host, &Key::INSECURE);
        assert_eq!(
            encode_frame(&Message::Heartbeat, 1, &mut host, &mut out),
            Err(EncodeError::NoSession)
        );
        let hello = Message::Hello(crate::Hello::new([1; 16]));
        assert!(encode_frame(&hello, 1, &mut host, &mut out).is_ok());
    }

    #[test]
    fn decode_frame_classifies_version_and_kind() {
        let mut out = [0u8; MAX_FRAME_LEN];
        // A heartbeat with its tag rewritten and its CRC recomputed.
        let next = PROTOCOL_VERSION + 1;
        for (tag, want) in [
            ((next << 4) | 7, DecodeError::BadVersion(next)),
            ((PROTOCOL_VERSION << 4) | 0xF, DecodeError::UnknownKind(15)),
        ] {
            let mut raw = [0u8; 1 + 1 + MIN_TRAILER_LEN + CRC_LEN];
            raw[0] = tag;
            raw[1] = 0x05;
            raw[3] = 0x01;
            let end = raw.len() - CRC_LEN;
            let crc = FRAME_CRC.checksum(&raw[..end]).to_le_bytes();
            raw[end..].copy_from_slice(&crc);
            let n = cobs_encode(&raw, &mut out).unwrap();
            let mut auth = LinkAuth::new(Role::Planner, &Key::INSECURE);
            assert_eq!(decode_frame(&mut out[..n], &mut auth), Err(want));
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
        let msg = Message::TickInput(t.clone());
        let raw_len = write_raw(&msg, u32::MAX, &key(), 1, u32::MAX, &mut raw).unwrap();
        assert_eq!(raw_len, MAX_RAW_LEN, "MaxSize of TickInput is exact");
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = encode_signed(&msg, u32::MAX, &key(), 1, u32::MAX, &mut out).unwrap();
        assert!(n <= MAX_FRAME_LEN);
        let chunk = ConfigChunk {
            index: u8::MAX,
            data: heapless::Vec::from_slice(&[0u8; crate::CONFIG_CHUNK_LEN]).unwrap(),
        };
        let msg = Message::ConfigChunk(chunk);
        let n = encode_signed(&msg, u32::MAX, &key(), 1, u32::MAX, &mut out).unwrap();
        assert!(n <= MAX_FRAME_LEN);
    }
}
