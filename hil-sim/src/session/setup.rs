//! The session's set-up (protocol/SPEC.md §5): Hello → HelloAck, retried, so that a planner that
//! is still starting is waited for; then ConfigBegin + ConfigChunks → ConfigAck. Both are done
//! again after the planner is restarted.

use std::time::Instant;

use planner::serve::Detail;
use protocol::{ConfigSplitter, Features, Hello, Message, PROTOCOL_VERSION};

use super::{RunError, RunOptions};
use crate::link::{Link, LinkError};

/// The host's frame counter: every frame the host sends takes the next number.
pub(super) struct Seq(pub(super) u32);

impl Seq {
    pub(super) fn next(&mut self) -> u32 {
        self.0 = self.0.wrapping_add(1);
        self.0
    }
}

/// Hello until a HelloAck of this protocol version answers it (`hello_attempts` tries, each
/// waiting `timeout`); the planner's optional features, as its HelloAck announces them.
pub(super) fn handshake(
    link: &mut dyn Link,
    seq: &mut Seq,
    opts: &RunOptions,
) -> Result<Features, RunError> {
    // One fresh nonce per handshake, the same for its retries: a HelloAck that answers an
    // earlier attempt then verifies and is told apart by its seq (counted as a replay, not as
    // a forgery; protocol::auth).
    let nonce =
        crate::link::keys::random_nonce().map_err(|e| RunError::Handshake(e.to_string()))?;
    for _ in 0..opts.hello_attempts.max(1) {
        let s = seq.next();
        link.send(s, &Message::Hello(Hello::new(nonce)))
            .map_err(|e| RunError::Handshake(e.to_string()))?;
        let deadline = Instant::now() + opts.timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match link.recv(left) {
                Ok((h, Message::HelloAck(ack))) if h.seq == s => {
                    if ack.protocol_version != PROTOCOL_VERSION {
                        return Err(RunError::Handshake(format!(
                            "the planner speaks protocol version {}, this host {}",
                            ack.protocol_version, PROTOCOL_VERSION
                        )));
                    }
                    return Ok(ack.features);
                }
                Ok((h, Message::Nack(n))) if h.seq == s => {
                    return Err(RunError::Handshake(format!(
                        "{}: {}",
                        n.code,
                        Detail(&n.detail)
                    )))
                }
                // An answer to an earlier Hello, or noise from a previous session.
                Ok(_) => continue,
                Err(LinkError::Timeout) => break,
                Err(e) => {
                    let peer = link.peer_status();
                    return Err(RunError::Handshake(match peer {
                        Some(p) => format!("{e}; {p}"),
                        None => e.to_string(),
                    }));
                }
            }
        }
    }
    let peer = link.peer_status();
    Err(RunError::Handshake(format!(
        "no HelloAck after {} attempts ({} ms each){}",
        opts.hello_attempts.max(1),
        opts.timeout.as_millis(),
        peer.map(|p| format!("; {p}")).unwrap_or_default()
    )))
}

/// The Config in chunks, then its ConfigAck (with the CRC of what was sent); a Nack refuses it.
pub(super) fn send_config(
    link: &mut dyn Link,
    seq: &mut Seq,
    config: &protocol::Config,
    opts: &RunOptions,
) -> Result<(), RunError> {
    let refused = |e: String| RunError::ConfigRefused(e);
    let splitter = ConfigSplitter::new(config).map_err(|e| refused(e.to_string()))?;
    link.send(seq.next(), &Message::ConfigBegin(splitter.begin()))
        .map_err(|e| refused(e.to_string()))?;
    let mut last = 0;
    for i in 0..splitter.chunk_count() {
        let chunk = splitter
            .chunk(i)
            .ok_or_else(|| refused(format!("chunk {i} missing")))?;
        last = seq.next();
        link.send(last, &Message::ConfigChunk(chunk))
            .map_err(|e| refused(e.to_string()))?;
    }
    let deadline = Instant::now() + opts.timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match link.recv(left) {
            Ok((h, Message::ConfigAck(ack))) if h.seq == last => {
                let want = splitter.begin().crc32;
                if ack.crc32 != want {
                    return Err(refused(format!(
                        "ConfigAck for CRC {:#010x}, sent {want:#010x}",
                        ack.crc32
                    )));
                }
                return Ok(());
            }
            Ok((_, Message::Nack(n))) => {
                return Err(refused(format!("{}: {}", n.code, Detail(&n.detail))))
            }
            Ok(_) => continue,
            Err(e) => {
                let peer = link.peer_status();
                return Err(refused(match peer {
                    Some(p) => format!("{e}; {p}"),
                    None => e.to_string(),
                }));
            }
        }
    }
}
