//! Transport layer: frames over any `embedded_io` byte stream.
//!
//! The same [`Transport`] serves a UART on the MCU, and on the host a pty or a `serialport`
//! wrapped in `embedded_io_adapters::std::FromStd`.
//!
//! Panic contract: no method panics on any received bytes. [`Transport::recv`] blocks in the
//! underlying `read` as that trait defines; between reads it does bounded work.

use embedded_io::{Read, Write};

use crate::auth::LinkAuth;
use crate::decoder::{Decoder, DecoderStats, FeedResult};
use crate::frame::{encode_frame, DecodeError, EncodeError, Header, MAX_FRAME_LEN};
use crate::message::Message;

/// Bytes asked of the underlying reader per `read` call.
pub const RX_CHUNK_LEN: usize = 64;

/// Why [`Transport::send`] failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SendError<E> {
    /// The message could not be encoded.
    Encode(EncodeError),
    /// The writer failed.
    Io(E),
}

/// Why [`Transport::recv`] returned without a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecvError<E> {
    /// A frame was rejected (and counted). The line is usable: call `recv` again.
    Decode(DecodeError),
    /// The reader reported end of stream.
    Eof,
    /// The reader failed.
    Io(E),
}

impl<E: core::fmt::Debug> core::fmt::Display for SendError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SendError::Encode(e) => write!(f, "encode: {e}"),
            SendError::Io(e) => write!(f, "write: {e:?}"),
        }
    }
}

impl<E: core::fmt::Debug> core::fmt::Display for RecvError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RecvError::Decode(e) => write!(f, "decode: {e}"),
            RecvError::Eof => f.write_str("end of stream"),
            RecvError::Io(e) => write!(f, "read: {e:?}"),
        }
    }
}

impl<E: core::fmt::Debug> core::error::Error for SendError<E> {}
impl<E: core::fmt::Debug> core::error::Error for RecvError<E> {}

/// Sends and receives whole messages over a byte stream.
pub struct Transport<T> {
    io: T,
    decoder: Decoder,
    auth: LinkAuth,
    rx: [u8; RX_CHUNK_LEN],
    rx_start: usize,
    rx_end: usize,
    tx: [u8; MAX_FRAME_LEN],
}

impl<T: Read + Write> Transport<T> {
    /// Wraps a byte stream; `auth` signs what is sent and judges what is received.
    pub fn new(io: T, auth: LinkAuth) -> Self {
        Transport {
            io,
            decoder: Decoder::new(),
            auth,
            rx: [0; RX_CHUNK_LEN],
            rx_start: 0,
            rx_end: 0,
            tx: [0; MAX_FRAME_LEN],
        }
    }

    /// Encodes `msg` with sequence number `seq`, signs it (the next counter of the session in
    /// force, [`LinkAuth::seal`]), writes the frame and flushes.
    ///
    /// Never inlined (like [`Transport::recv`]): the encoder's temporaries then live in a frame
    /// of their own, popped before the caller's next step, instead of widening the caller's
    /// frame (on the MCU the tick loop's frame was the stack's peak with both inlined:
    /// docs/PERFORMANCE.md, “Firmware under QEMU — the first measurement”).
    #[inline(never)]
    pub fn send(&mut self, seq: u32, msg: &Message) -> Result<(), SendError<T::Error>> {
        let n = encode_frame(msg, seq, &mut self.auth, &mut self.tx).map_err(SendError::Encode)?;
        let frame = self.tx.get(..n).unwrap_or(&[]);
        self.io.write_all(frame).map_err(SendError::Io)?;
        self.io.flush().map_err(SendError::Io)
    }

    /// Reads until a frame ends; returns its message if it passed every check, authentication
    /// included, or the reason it was rejected (counted in [`Transport::stats`]).
    #[inline(never)]
    pub fn recv(&mut self) -> Result<(Header, Message), RecvError<T::Error>> {
        loop {
            if self.rx_start < self.rx_end {
                let pending = self.rx.get(self.rx_start..self.rx_end).unwrap_or(&[]);
                // Each arm returns what it got directly: no intermediate holding a Message
                // (≈ 1 KB, which on the MCU would be one more copy on the stack).
                match self.decoder.feed(pending, &mut self.auth) {
                    FeedResult::Consumed => self.rx_start = self.rx_end,
                    FeedResult::Frame {
                        header,
                        message,
                        remaining,
                    } => {
                        self.rx_start = self.rx_end - remaining.len();
                        return Ok((header, message));
                    }
                    FeedResult::Error { error, remaining } => {
                        self.rx_start = self.rx_end - remaining.len();
                        return Err(RecvError::Decode(error));
                    }
                }
            }
            let n = self.io.read(&mut self.rx).map_err(RecvError::Io)?;
            if n == 0 {
                return Err(RecvError::Eof);
            }
            self.rx_start = 0;
            self.rx_end = n.min(RX_CHUNK_LEN);
        }
    }

    /// The decoder's counters.
    pub fn stats(&self) -> DecoderStats {
        self.decoder.stats()
    }

    /// The authentication state (sessions, their counters).
    pub fn auth(&self) -> &LinkAuth {
        &self.auth
    }

    /// The authentication state, to reset it or to make a planner nonce.
    pub fn auth_mut(&mut self) -> &mut LinkAuth {
        &mut self.auth
    }

    /// The underlying stream, to look at.
    pub fn inner(&self) -> &T {
        &self.io
    }

    /// The underlying stream.
    pub fn inner_mut(&mut self) -> &mut T {
        &mut self.io
    }

    /// Gives the stream back; bytes received but not yet decoded are dropped.
    pub fn into_inner(self) -> T {
        self.io
    }
}
