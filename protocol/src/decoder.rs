//! The incremental stream decoder, shared by the firmware and the host.
//!
//! Feed it whatever chunks the line delivers (one byte from a UART interrupt, 4 KiB from a pty
//! read). Each call to [`Decoder::feed`] consumes bytes up to and including the first frame
//! delimiter that ends a frame, and hands back the bytes it did not look at, like postcard's
//! `CobsAccumulator`.
//!
//! Resynchronisation rule: a 0x00 byte always ends the current frame. Whatever precedes it is
//! judged as one frame; bytes after it start a new one. Garbage therefore costs at most the
//! frame it lands in (and the frame it merges with, if it destroys a delimiter), and the next
//! frame after the next delimiter decodes. An empty frame (two delimiters in a row) is idle
//! line and not an error, so a sender may prefix a frame with 0x00 to flush a receiver.
//!
//! Panic contract: [`Decoder::feed`] never panics and never allocates, whatever the bytes. It
//! does bounded work per call: O(len(bytes)) to scan, plus at most one frame decode of at most
//! [`MAX_FRAME_LEN`] bytes.

use crate::auth::LinkAuth;
use crate::frame::{decode_frame, DecodeError, Header, MAX_FRAME_LEN};
use crate::message::Message;

/// Counters of the decoder's outcomes. They saturate instead of wrapping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    /// Frames decoded.
    pub frames_ok: u32,
    /// Frames whose CRC did not match.
    pub bad_crc: u32,
    /// Frames longer than [`MAX_FRAME_LEN`].
    pub oversize: u32,
    /// CRC-valid frames of an unknown kind.
    pub unknown_kind: u32,
    /// CRC-valid frames of another protocol version.
    pub bad_version: u32,
    /// Bad COBS, too short, or a payload that did not parse.
    pub malformed: u32,
    /// CRC-valid frames that failed authentication (forged, reflected, another session's).
    pub auth_failed: u32,
    /// Authentic frames dropped as replays (counter seen or below the window).
    pub replayed: u32,
}

impl DecoderStats {
    /// All errors together.
    pub fn errors(&self) -> u32 {
        self.bad_crc
            .saturating_add(self.oversize)
            .saturating_add(self.unknown_kind)
            .saturating_add(self.bad_version)
            .saturating_add(self.malformed)
            .saturating_add(self.auth_failed)
            .saturating_add(self.replayed)
    }

    /// Frames dropped by authentication: failed tags and replays.
    pub fn auth_drops(&self) -> u32 {
        self.auth_failed.saturating_add(self.replayed)
    }

    fn count(&mut self, e: DecodeError) {
        let c = match e {
            DecodeError::BadCrc => &mut self.bad_crc,
            DecodeError::Oversize => &mut self.oversize,
            DecodeError::UnknownKind(_) => &mut self.unknown_kind,
            DecodeError::BadVersion(_) => &mut self.bad_version,
            DecodeError::Malformed => &mut self.malformed,
            DecodeError::AuthFailed => &mut self.auth_failed,
            DecodeError::Replayed => &mut self.replayed,
        };
        *c = c.saturating_add(1);
    }
}

/// The outcome of one [`Decoder::feed`] call.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)] // One message in flight; no alloc.
pub enum FeedResult<'a> {
    /// Every byte was consumed and no frame ended.
    Consumed,
    /// A frame ended and decoded.
    Frame {
        /// Its header.
        header: Header,
        /// Its message.
        message: Message,
        /// The bytes after its delimiter, not yet looked at.
        remaining: &'a [u8],
    },
    /// A frame ended and was rejected (and counted).
    Error {
        /// Why.
        error: DecodeError,
        /// The bytes after its delimiter, not yet looked at.
        remaining: &'a [u8],
    },
}

/// Longest COBS body the decoder keeps (a frame without its delimiter).
const BUF_LEN: usize = MAX_FRAME_LEN - 1;

/// Incremental frame decoder; see the module docs.
#[derive(Debug, Clone)]
pub struct Decoder {
    buf: [u8; BUF_LEN],
    len: usize,
    overflow: bool,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// An empty decoder.
    pub const fn new() -> Self {
        Decoder {
            buf: [0; BUF_LEN],
            len: 0,
            overflow: false,
            stats: DecoderStats {
                frames_ok: 0,
                bad_crc: 0,
                oversize: 0,
                unknown_kind: 0,
                bad_version: 0,
                malformed: 0,
                auth_failed: 0,
                replayed: 0,
            },
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Drops a partly received frame (the counters stay).
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflow = false;
    }

    /// Bytes of the frame in progress.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Consumes `bytes` up to the end of the first frame that ends in them, and judges that
    /// frame with `auth` ([`decode_frame`]); see the module docs.
    pub fn feed<'a>(&mut self, bytes: &'a [u8], auth: &mut LinkAuth) -> FeedResult<'a> {
        for (i, &b) in bytes.iter().enumerate() {
            if b != 0 {
                if self.overflow {
                    continue;
                }
                match self.buf.get_mut(self.len) {
                    Some(slot) => {
                        *slot = b;
                        self.len += 1;
                    }
                    None => {
                        self.overflow = true;
                        self.len = 0;
                    }
                }
                continue;
            }
            let remaining = bytes.get(i + 1..).unwrap_or(&[]);
            let len = core::mem::replace(&mut self.len, 0);
            let result = if core::mem::replace(&mut self.overflow, false) {
                Err(DecodeError::Oversize)
            } else if len == 0 {
                continue;
            } else {
                match self.buf.get_mut(..len) {
                    Some(frame) => decode_frame(frame, auth),
                    None => Err(DecodeError::Malformed),
                }
            };
            return match result {
                Ok((header, message)) => {
                    self.stats.frames_ok = self.stats.frames_ok.saturating_add(1);
                    FeedResult::Frame {
                        header,
                        message,
                        remaining,
                    }
                }
                Err(error) => {
                    self.stats.count(error);
                    FeedResult::Error { error, remaining }
                }
            };
        }
        FeedResult::Consumed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::auth::{FrameKey, Key, Role, HOST_TO_PLANNER};
    use crate::frame::encode_signed;
    use crate::Message;

    fn planner() -> LinkAuth {
        LinkAuth::new(Role::Planner, &Key::INSECURE)
    }

    /// A Hello (under the team key, counter 0) with header seq `seq`.
    fn hello(seq: u32, out: &mut [u8]) -> usize {
        let k = FrameKey::new(&Key::INSECURE);
        let msg = Message::Hello(crate::Hello::new([0; 16]));
        encode_signed(&msg, seq, &k, HOST_TO_PLANNER, 0, out).unwrap()
    }

    #[test]
    fn frame_fed_byte_by_byte_decodes_once() {
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = hello(300, &mut out);
        let mut d = Decoder::new();
        let mut auth = planner();
        let mut frames = 0;
        for (i, b) in out[..n].iter().enumerate() {
            match d.feed(core::slice::from_ref(b), &mut auth) {
                FeedResult::Consumed => assert!(i < n - 1),
                FeedResult::Frame {
                    header,
                    message,
                    remaining,
                } => {
                    assert_eq!(i, n - 1);
                    assert_eq!(header.seq, 300);
                    assert!(matches!(message, Message::Hello(_)));
                    assert!(remaining.is_empty());
                    frames += 1;
                }
                FeedResult::Error { error, .. } => panic!("{error}"),
            }
        }
        assert_eq!(frames, 1);
        assert_eq!(d.stats().frames_ok, 1);
    }

    #[test]
    fn oversize_is_reported_once_at_the_next_delimiter_and_resyncs() {
        let mut d = Decoder::new();
        let mut auth = planner();
        let junk = [0x55u8; MAX_FRAME_LEN + 10];
        assert_eq!(d.feed(&junk, &mut auth), FeedResult::Consumed);
        let mut out = [0u8; MAX_FRAME_LEN];
        out[0] = 0;
        let n = hello(7, &mut out[1..]);
        let rest = match d.feed(&out[..n + 1], &mut auth) {
            FeedResult::Error {
                error: DecodeError::Oversize,
                remaining,
            } => remaining,
            other => panic!("{other:?}"),
        };
        assert!(
            matches!(d.feed(rest, &mut auth), FeedResult::Frame { header, .. } if header.seq == 7)
        );
        assert_eq!(d.stats().oversize, 1);
        assert_eq!(d.stats().frames_ok, 1);
    }

    #[test]
    fn idle_delimiters_are_not_errors() {
        let mut d = Decoder::new();
        assert_eq!(d.feed(&[0, 0, 0], &mut planner()), FeedResult::Consumed);
        assert_eq!(d.stats(), DecoderStats::default());
    }

    #[test]
    fn two_frames_in_one_chunk_are_returned_one_per_call() {
        let mut buf = [0u8; 2 * MAX_FRAME_LEN];
        let a = hello(1, &mut buf);
        let b = hello(2, &mut buf[a..]);
        let mut d = Decoder::new();
        let mut auth = planner();
        let FeedResult::Frame {
            header, remaining, ..
        } = d.feed(&buf[..a + b], &mut auth)
        else {
            panic!("first frame");
        };
        assert_eq!(header.seq, 1);
        assert_eq!(remaining.len(), b);
        let FeedResult::Frame {
            header, remaining, ..
        } = d.feed(remaining, &mut auth)
        else {
            panic!("second frame");
        };
        assert_eq!(header.seq, 2);
        assert!(remaining.is_empty());
    }
}
