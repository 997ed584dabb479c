//! Chunked Config transfer.
//!
//! A [`Config`] at capacity is larger than a frame, so it travels as its postcard bytes cut in
//! [`CONFIG_CHUNK_LEN`]-byte pieces: one [`ConfigBegin`] (length, chunk count, CRC-32C of the
//! whole), then [`ConfigChunk`]s numbered 0, 1, … in order. [`ConfigSplitter`] produces these
//! messages; [`ConfigAssembler`] collects them and yields the Config only when every chunk
//! arrived, in order, with the right lengths, and the whole passes its CRC and parses exactly.
//!
//! Panic contract: nothing here panics on any input; each call does work bounded by
//! [`CONFIG_MAX_LEN`].

use postcard::experimental::max_size::MaxSize;

use crate::frame::{EncodeError, FRAME_CRC};
use crate::message::{Config, ConfigBegin, ConfigChunk, Message};
use crate::CONFIG_CHUNK_LEN;

/// Longest serialised Config, bytes.
pub const CONFIG_MAX_LEN: usize = Config::POSTCARD_MAX_SIZE;
/// Most chunks a Config can need.
pub const CONFIG_MAX_CHUNKS: usize = CONFIG_MAX_LEN.div_ceil(CONFIG_CHUNK_LEN);

const _: () = assert!(CONFIG_MAX_LEN <= u16::MAX as usize && CONFIG_MAX_CHUNKS <= u8::MAX as usize);

/// Number of chunks for `total_len` bytes.
pub const fn chunk_count(total_len: usize) -> usize {
    total_len.div_ceil(CONFIG_CHUNK_LEN)
}

/// Splits a Config into its transfer messages: a [`Message::ConfigBegin`], then one
/// [`Message::ConfigChunk`] per chunk, in order (as an iterator).
#[derive(Debug, Clone)]
pub struct ConfigSplitter {
    buf: [u8; CONFIG_MAX_LEN],
    len: usize,
    next: usize,
}

impl ConfigSplitter {
    /// Serialises `config`.
    pub fn new(config: &Config) -> Result<Self, EncodeError> {
        let mut buf = [0u8; CONFIG_MAX_LEN];
        let len = postcard::to_slice(config, &mut buf)
            .map_err(|_| EncodeError::Serialize)?
            .len();
        Ok(ConfigSplitter { buf, len, next: 0 })
    }

    /// The serialised Config.
    pub fn bytes(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }

    /// The announcing message.
    #[allow(
        clippy::cast_possible_truncation,
        reason = "len ≤ CONFIG_MAX_LEN ≤ u16::MAX (const-asserted above)"
    )]
    pub fn begin(&self) -> ConfigBegin {
        ConfigBegin {
            total_len: self.len as u16,
            chunk_count: self.chunk_count(),
            crc32: FRAME_CRC.checksum(self.bytes()),
        }
    }

    /// How many chunks follow the begin message.
    #[allow(
        clippy::cast_possible_truncation,
        reason = "len ≤ CONFIG_MAX_LEN, so chunk_count ≤ CONFIG_MAX_CHUNKS ≤ u8::MAX (const-asserted above)"
    )]
    pub fn chunk_count(&self) -> u8 {
        chunk_count(self.len) as u8
    }

    /// Chunk `index`, if there is one.
    pub fn chunk(&self, index: u8) -> Option<ConfigChunk> {
        let start = usize::from(index) * CONFIG_CHUNK_LEN;
        let end = (start + CONFIG_CHUNK_LEN).min(self.len);
        let piece = self.bytes().get(start..end).filter(|p| !p.is_empty())?;
        let data = heapless::Vec::from_slice(piece).ok()?;
        Some(ConfigChunk { index, data })
    }
}

impl Iterator for ConfigSplitter {
    type Item = Message;

    fn next(&mut self) -> Option<Message> {
        let msg = match self.next {
            0 => Message::ConfigBegin(self.begin()),
            i => Message::ConfigChunk(self.chunk(u8::try_from(i - 1).ok()?)?),
        };
        self.next += 1;
        Some(msg)
    }
}

/// Why a Config transfer step was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ChunkError {
    /// `ConfigBegin.total_len` is 0 or exceeds [`CONFIG_MAX_LEN`]. No transfer in progress.
    BadTotalLength {
        /// The announced length.
        total_len: u16,
    },
    /// `ConfigBegin.chunk_count` does not match `total_len`. No transfer in progress.
    BadChunkCount {
        /// The announced count.
        chunk_count: u8,
    },
    /// A chunk with no transfer in progress.
    NoTransfer,
    /// A chunk after a missing one; the transfer is aborted (it cannot complete).
    OutOfOrder {
        /// The index awaited.
        expected: u8,
        /// The index received.
        got: u8,
    },
    /// A chunk already received; ignored, the transfer goes on.
    Duplicate {
        /// Its index.
        index: u8,
    },
    /// A chunk of the wrong length; the transfer is aborted.
    BadLength {
        /// Its index.
        index: u8,
    },
    /// All chunks arrived but the whole fails its CRC; the transfer is aborted.
    CrcMismatch,
    /// All chunks arrived and the CRC matches, but the bytes are no Config; aborted.
    Malformed,
}

impl crate::describe::Describe for ChunkError {
    fn describe(&self, out: &mut dyn crate::describe::Sink) {
        match *self {
            ChunkError::BadTotalLength { total_len } => {
                out.text("config_begin.total_len: ");
                out.number(u32::from(total_len));
                out.text(" not in 1..=");
                out.number(u32::try_from(CONFIG_MAX_LEN).unwrap_or(u32::MAX));
            }
            ChunkError::BadChunkCount { chunk_count } => {
                out.text("config_begin.chunk_count: ");
                out.number(u32::from(chunk_count));
                out.text(" does not match total_len");
            }
            ChunkError::NoTransfer => out.text("config_chunk: no transfer in progress"),
            ChunkError::OutOfOrder { expected, got } => {
                out.text("config_chunk.index: got ");
                out.number(u32::from(got));
                out.text(", expected ");
                out.number(u32::from(expected));
            }
            ChunkError::Duplicate { index } => {
                out.text("config_chunk.index: ");
                out.number(u32::from(index));
                out.text(" duplicate");
            }
            ChunkError::BadLength { index } => {
                out.text("config_chunk[");
                out.number(u32::from(index));
                out.text("].data: bad length");
            }
            ChunkError::CrcMismatch => out.text("config: CRC mismatch"),
            ChunkError::Malformed => out.text("config: does not parse"),
        }
    }
}

impl crate::describe::Coded for ChunkError {
    const KIND: &'static str = "K";

    fn code(&self) -> [u32; 3] {
        match *self {
            ChunkError::BadTotalLength { total_len } => [0, u32::from(total_len), 0],
            ChunkError::BadChunkCount { chunk_count } => [1, u32::from(chunk_count), 0],
            ChunkError::NoTransfer => [2, 0, 0],
            ChunkError::OutOfOrder { expected, got } => [3, u32::from(expected), u32::from(got)],
            ChunkError::Duplicate { index } => [4, u32::from(index), 0],
            ChunkError::BadLength { index } => [5, u32::from(index), 0],
            ChunkError::CrcMismatch => [6, 0, 0],
            ChunkError::Malformed => [7, 0, 0],
        }
    }

    fn from_code([tag, a, b]: [u32; 3]) -> Option<Self> {
        let byte = |n: u32| u8::try_from(n).ok();
        let e = match (tag, b) {
            (0, 0) => ChunkError::BadTotalLength {
                total_len: u16::try_from(a).ok()?,
            },
            (1, 0) => ChunkError::BadChunkCount {
                chunk_count: byte(a)?,
            },
            (2, 0) if a == 0 => ChunkError::NoTransfer,
            (3, _) => ChunkError::OutOfOrder {
                expected: byte(a)?,
                got: byte(b)?,
            },
            (4, 0) => ChunkError::Duplicate { index: byte(a)? },
            (5, 0) => ChunkError::BadLength { index: byte(a)? },
            (6, 0) if a == 0 => ChunkError::CrcMismatch,
            (7, 0) if a == 0 => ChunkError::Malformed,
            _ => return None,
        };
        Some(e)
    }
}

impl core::fmt::Display for ChunkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        crate::describe::display(self, f)
    }
}

impl core::error::Error for ChunkError {}

#[derive(Debug, Clone, Copy)]
struct Transfer {
    begin: ConfigBegin,
    next: u8,
}

/// Collects Config chunks; see the module docs.
#[derive(Debug, Clone)]
pub struct ConfigAssembler {
    buf: [u8; CONFIG_MAX_LEN],
    transfer: Option<Transfer>,
}

impl Default for ConfigAssembler {
    fn default() -> Self {
        Self::new()
    }
}

impl ConfigAssembler {
    /// No transfer in progress.
    pub const fn new() -> Self {
        ConfigAssembler {
            buf: [0; CONFIG_MAX_LEN],
            transfer: None,
        }
    }

    /// `(next chunk index, chunk count)` of the transfer in progress.
    pub fn in_progress(&self) -> Option<(u8, u8)> {
        self.transfer.map(|t| (t.next, t.begin.chunk_count))
    }

    /// Drops the transfer in progress.
    pub fn abort(&mut self) {
        self.transfer = None;
    }

    /// Starts a transfer, dropping any in progress.
    pub fn begin(&mut self, begin: &ConfigBegin) -> Result<(), ChunkError> {
        self.transfer = None;
        let total = usize::from(begin.total_len);
        if total == 0 || total > CONFIG_MAX_LEN {
            return Err(ChunkError::BadTotalLength {
                total_len: begin.total_len,
            });
        }
        if usize::from(begin.chunk_count) != chunk_count(total) {
            return Err(ChunkError::BadChunkCount {
                chunk_count: begin.chunk_count,
            });
        }
        self.transfer = Some(Transfer {
            begin: *begin,
            next: 0,
        });
        Ok(())
    }

    /// Takes one chunk. Returns the Config when this chunk completes a valid transfer.
    pub fn chunk(&mut self, chunk: &ConfigChunk) -> Result<Option<Config>, ChunkError> {
        let Some(mut t) = self.transfer else {
            return Err(ChunkError::NoTransfer);
        };
        if chunk.index < t.next {
            return Err(ChunkError::Duplicate { index: chunk.index });
        }
        self.transfer = None; // Every outcome below but success-in-progress aborts.
        if chunk.index > t.next {
            return Err(ChunkError::OutOfOrder {
                expected: t.next,
                got: chunk.index,
            });
        }
        let total = usize::from(t.begin.total_len);
        let start = usize::from(chunk.index) * CONFIG_CHUNK_LEN;
        let end = (start + CONFIG_CHUNK_LEN).min(total);
        let bad_length = ChunkError::BadLength { index: chunk.index };
        let slot = self.buf.get_mut(start..end).ok_or(bad_length)?;
        if slot.len() != chunk.data.len() {
            return Err(bad_length);
        }
        slot.copy_from_slice(&chunk.data);
        t.next += 1;
        if t.next < t.begin.chunk_count {
            self.transfer = Some(t);
            return Ok(None);
        }
        let bytes = self.buf.get(..total).ok_or(ChunkError::Malformed)?;
        if FRAME_CRC.checksum(bytes) != t.begin.crc32 {
            return Err(ChunkError::CrcMismatch);
        }
        match postcard::take_from_bytes::<Config>(bytes) {
            Ok((config, [])) => Ok(Some(config)),
            _ => Err(ChunkError::Malformed),
        }
    }

    /// Feeds a ConfigBegin or ConfigChunk message; other messages are ignored (`Ok(None)`).
    pub fn handle(&mut self, msg: &Message) -> Result<Option<Config>, ChunkError> {
        match msg {
            Message::ConfigBegin(b) => self.begin(b).map(|()| None),
            Message::ConfigChunk(c) => self.chunk(c),
            _ => Ok(None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::describe::{Coded, Describe, Text};

    /// Every ChunkError comes back from its code, and describes itself the same way.
    #[test]
    fn every_chunk_error_round_trips_through_its_code() {
        let all = [
            ChunkError::BadTotalLength { total_len: 65_535 },
            ChunkError::BadChunkCount { chunk_count: 3 },
            ChunkError::NoTransfer,
            ChunkError::OutOfOrder {
                expected: 2,
                got: 5,
            },
            ChunkError::Duplicate { index: 1 },
            ChunkError::BadLength { index: 255 },
            ChunkError::CrcMismatch,
            ChunkError::Malformed,
        ];
        for e in all {
            let mut code = Text::<64>::new();
            e.write_code(&mut code);
            let back = ChunkError::parse_code(code.as_str());
            assert_eq!(back, Some(e), "{}", code.as_str());
            let (mut a, mut b) = (Text::<64>::new(), Text::<64>::new());
            e.describe(&mut a);
            back.unwrap().describe(&mut b);
            assert_eq!(a, b);
        }
        assert_eq!(ChunkError::from_code([8, 0, 0]), None);
        assert_eq!(ChunkError::from_code([4, 256, 0]), None);
    }
}
