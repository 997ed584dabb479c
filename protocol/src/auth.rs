//! Frame authentication: HMAC-SHA256 tags, session keys, replay windows (SPEC.md §3.1, §4.1).
//!
//! Every frame carries an auth trailer between its body and its CRC:
//!
//! ```text
//! raw     = tag ‖ seq ‖ body ‖ link_id (u8) ‖ counter (u32 varint) ‖ mac8 ‖ crc32c(everything before)
//! mac8    = HMAC-SHA256(key, "vigil-v4" ‖ tag ‖ seq ‖ body ‖ link_id ‖ counter)[..8]
//! ```
//!
//! - `link_id` is the direction: [`HOST_TO_PLANNER`] (0) or [`PLANNER_TO_HOST`] (1). It is
//!   inside the MAC, so a planner's frame reflected back to the planner fails.
//! - `key` is the long-term team key K for a Hello (counter 0), and the session key K_s for
//!   every other frame:
//!   `K_s = HMAC-SHA256(K, "vigil session" ‖ nonce_h ‖ nonce_p)`, from the Hello's and the
//!   HelloAck's nonces. The HelloAck is the first frame under K_s (counter 0); every later
//!   frame, either way, takes its direction's next counter from 1.
//! - The receiver keeps a [`ReplayWindow`] per session and direction and drops a counter it
//!   has seen or that is 64 or more below the highest one seen.
//! - The 8-byte tag is compared in constant time (every byte, no early exit).
//!
//! HMAC-SHA256 (RFC 2104) is written here on RustCrypto's SHA-256 compression function
//! (`sha2::block_api::compress256`) rather than taken from the `hmac` crate: with the hashing
//! state kept as the two 32-byte chaining values after the pads, a prepared key is 64 bytes of
//! RAM instead of about 200, and the image is smaller (docs/PERFORMANCE.md, "Authentication").
//! The tests check it against RFC 4231's vectors and against the `hmac` crate on random
//! inputs.
//!
//! An "insecure" link is the same format with the all-zero key [`Key::INSECURE`]: no
//! protection, one code path.
//!
//! The receiving end's rules are [`LinkAuth`]'s: [`LinkAuth::open`] judges a received frame,
//! [`LinkAuth::seal`] chooses the key and counter of a frame to send.
//!
//! Panic contract: nothing here panics, whatever the input.

use sha2::block_api::compress256;

use crate::message::Message;

/// Bytes of a team or session key (256 bits).
pub const KEY_LEN: usize = 32;
/// Bytes of the truncated tag on the wire (64 bits).
pub const TAG_LEN: usize = 8;
/// Bytes of a Hello / HelloAck nonce.
pub const NONCE_LEN: usize = 16;
/// Longest auth trailer: link_id 1, counter ≤ 5, tag 8.
pub const MAX_TRAILER_LEN: usize = 1 + 5 + TAG_LEN;
/// Shortest auth trailer: link_id 1, a 1-byte counter, tag 8.
pub const MIN_TRAILER_LEN: usize = 1 + 1 + TAG_LEN;
/// The domain prefix of every frame MAC.
pub const FRAME_DOMAIN: &[u8] = b"vigil-v4";
/// The domain prefix of the session-key derivation.
pub const SESSION_DOMAIN: &[u8] = b"vigil session";
/// The domain prefix of the planner's nonce derivation.
pub const NONCE_DOMAIN: &[u8] = b"vigil nonce";
/// `link_id` of a frame the host sends.
pub const HOST_TO_PLANNER: u8 = 0;
/// `link_id` of a frame the planner sends.
pub const PLANNER_TO_HOST: u8 = 1;
/// Counters a [`ReplayWindow`] remembers below the highest one seen.
pub const REPLAY_WINDOW: u32 = 64;

/// A 256-bit key: the team key K, or a session key K_s.
#[derive(Clone, PartialEq, Eq)]
pub struct Key(pub [u8; KEY_LEN]);

impl Key {
    /// The documented all-zero key of an insecure link (SPEC.md §4.1): the same frames,
    /// with no protection.
    pub const INSECURE: Key = Key([0; KEY_LEN]);

    /// Whether this is [`Key::INSECURE`].
    pub fn is_insecure(&self) -> bool {
        self.0 == [0; KEY_LEN]
    }
}

impl core::fmt::Debug for Key {
    /// Never prints the key.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(if self.is_insecure() {
            "Key(insecure)"
        } else {
            "Key(..)"
        })
    }
}

/// SHA-256's initial chaining value (FIPS 180-4 §5.3.3).
const SHA256_IV: [u32; 8] = [
    0x6a09_e667,
    0xbb67_ae85,
    0x3c6e_f372,
    0xa54f_f53a,
    0x510e_527f,
    0x9b05_688c,
    0x1f83_d9ab,
    0x5be0_cd19,
];

/// SHA-256 of a message whose first 64 bytes are already compressed into `state`: bytes are
/// buffered a block at a time; [`Sha256Tail::finish`] pads (0x80, zeros, the bit length
/// big-endian) and returns the digest.
struct Sha256Tail {
    state: [u32; 8],
    block: [u8; 64],
    used: usize,
    /// Message bytes so far, the first block included.
    total: u64,
}

impl Sha256Tail {
    /// After one block (a key pad) compressed into `state`.
    fn after_block(state: [u32; 8]) -> Self {
        Sha256Tail {
            state,
            block: [0; 64],
            used: 0,
            total: 64,
        }
    }

    fn push(&mut self, b: u8) {
        if let Some(slot) = self.block.get_mut(self.used) {
            *slot = b;
        }
        self.used += 1;
        if self.used == 64 {
            compress256(&mut self.state, core::slice::from_ref(&self.block));
            self.used = 0;
        }
    }

    fn update(&mut self, data: &[u8]) {
        for &b in data {
            self.push(b);
        }
        self.total = self.total.wrapping_add(data.len() as u64);
    }

    fn finish(mut self) -> [u8; 32] {
        let bits = self.total.wrapping_mul(8);
        self.push(0x80);
        while self.used != 56 {
            self.push(0);
        }
        for b in bits.to_be_bytes() {
            self.push(b);
        }
        let mut out = [0u8; 32];
        for (o, w) in out.chunks_exact_mut(4).zip(self.state) {
            o.copy_from_slice(&w.to_be_bytes());
        }
        out
    }
}

/// An HMAC-SHA256 key, prepared: the chaining values after the inner pad `K ⊕ 0x36…` and after
/// the outer pad `K ⊕ 0x5c…` (RFC 2104; a 32-byte key is zero-padded to SHA-256's 64-byte
/// block), so a MAC costs only its message's blocks and one outer block.
#[derive(Clone, Copy)]
struct HmacKey {
    inner: [u32; 8],
    outer: [u32; 8],
}

impl HmacKey {
    // Not inlined (nor `mac`): one copy for the team key, the session keys and the nonces
    // (flash, docs/PERFORMANCE.md).
    #[inline(never)]
    fn new(key: &[u8; KEY_LEN]) -> Self {
        let pad = |x: u8| {
            let mut block = [x; 64];
            for (b, k) in block.iter_mut().zip(key) {
                *b ^= k;
            }
            let mut state = SHA256_IV;
            compress256(&mut state, core::slice::from_ref(&block));
            state
        };
        HmacKey {
            inner: pad(0x36),
            outer: pad(0x5c),
        }
    }

    /// `HMAC(key, parts[0] ‖ parts[1] ‖ …)`.
    #[inline(never)]
    fn mac(&self, parts: &[&[u8]]) -> [u8; 32] {
        let mut inner = Sha256Tail::after_block(self.inner);
        for p in parts {
            inner.update(p);
        }
        let digest = inner.finish();
        let mut outer = Sha256Tail::after_block(self.outer);
        outer.update(&digest);
        outer.finish()
    }
}

/// A prepared frame-MAC key (HMAC-SHA256 with its pads already hashed): a frame's tag is
/// `HMAC(key, "vigil-v4" ‖ signed)[..8]`.
#[derive(Clone)]
pub struct FrameKey(HmacKey);

impl FrameKey {
    /// Prepares `key` for frame MACs.
    pub fn new(key: &Key) -> FrameKey {
        FrameKey(HmacKey::new(&key.0))
    }

    /// The 8-byte tag of `signed` (tag ‖ seq ‖ body ‖ link_id ‖ counter).
    pub fn tag(&self, signed: &[u8]) -> [u8; TAG_LEN] {
        let full = self.0.mac(&[FRAME_DOMAIN, signed]);
        let mut tag = [0u8; TAG_LEN];
        for (t, f) in tag.iter_mut().zip(full) {
            *t = f;
        }
        tag
    }

    /// Whether `tag` is the tag of `signed`, compared in constant time: every byte is looked
    /// at, whatever the first difference.
    pub fn verify(&self, signed: &[u8], tag: &[u8; TAG_LEN]) -> bool {
        let want = self.tag(signed);
        let diff = want.iter().zip(tag).fold(0u8, |d, (a, b)| d | (a ^ b));
        core::hint::black_box(diff) == 0
    }
}

impl core::fmt::Debug for FrameKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("FrameKey(..)")
    }
}

/// `K_s = HMAC-SHA256(K, "vigil session" ‖ nonce_h ‖ nonce_p)`.
pub fn session_key(team: &Key, nonce_h: &[u8; NONCE_LEN], nonce_p: &[u8; NONCE_LEN]) -> Key {
    Key(HmacKey::new(&team.0).mac(&[SESSION_DOMAIN, nonce_h, nonce_p]))
}

/// `HMAC-SHA256(key, message)`, for the tests and tools that check this module's HMAC.
pub fn hmac_sha256(key: &[u8; KEY_LEN], message: &[u8]) -> [u8; 32] {
    HmacKey::new(key).mac(&[message])
}

/// The auth trailer of a received frame, parsed but not yet judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Trailer {
    /// The direction the sender claims ([`HOST_TO_PLANNER`] or [`PLANNER_TO_HOST`]).
    pub link_id: u8,
    /// The sender's counter.
    pub counter: u32,
    /// The truncated tag.
    pub tag: [u8; TAG_LEN],
}

/// Which end of the link a [`LinkAuth`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The world: sends Hello, Config, TickInput.
    Host,
    /// The planner: answers.
    Planner,
}

impl Role {
    /// The `link_id` of the frames this end sends.
    pub fn tx_link_id(self) -> u8 {
        match self {
            Role::Host => HOST_TO_PLANNER,
            Role::Planner => PLANNER_TO_HOST,
        }
    }

    /// The `link_id` of the frames this end accepts.
    pub fn rx_link_id(self) -> u8 {
        match self {
            Role::Host => PLANNER_TO_HOST,
            Role::Planner => HOST_TO_PLANNER,
        }
    }
}

/// IPsec-style anti-replay window (RFC 4303 §3.4.3): the highest counter accepted and a
/// 64-bit map of the 64 counters at and below it (bit i: `top − i` was accepted).
///
/// A counter above `top` is new; one at or below `top − 64` is too old; one in between is new
/// only if its bit is clear. [`ReplayWindow::check`] only looks; [`ReplayWindow::accept`]
/// records, and is called only after the frame's tag verified, so a forged frame cannot move
/// the window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplayWindow {
    top: u32,
    seen: u64,
}

impl ReplayWindow {
    /// A window in which only counter 0 (the HelloAck, or the Hello) has been seen.
    pub const fn new() -> Self {
        ReplayWindow { top: 0, seen: 1 }
    }

    /// Whether `counter` is new.
    pub fn check(&self, counter: u32) -> bool {
        if counter > self.top {
            return true;
        }
        let behind = self.top - counter;
        behind < REPLAY_WINDOW && self.seen & (1u64 << behind) == 0
    }

    /// Records `counter` as seen (after [`ReplayWindow::check`] said it is new).
    pub fn accept(&mut self, counter: u32) {
        if counter > self.top {
            let ahead = counter - self.top;
            self.seen = if ahead >= REPLAY_WINDOW {
                0
            } else {
                self.seen << ahead
            };
            self.seen |= 1;
            self.top = counter;
        } else {
            let behind = self.top - counter;
            if behind < REPLAY_WINDOW {
                self.seen |= 1u64 << behind;
            }
        }
    }

    /// The highest counter accepted.
    pub fn top(&self) -> u32 {
        self.top
    }
}

impl Default for ReplayWindow {
    fn default() -> Self {
        Self::new()
    }
}

/// One session's keys and counters at one end.
#[derive(Debug, Clone)]
struct Session {
    key: FrameKey,
    /// The counter of the next frame this end sends.
    tx: u32,
    rx: ReplayWindow,
}

impl Session {
    #[cfg_attr(
        not(any(feature = "host-side", feature = "planner-side")),
        allow(dead_code, reason = "no handshake without a side")
    )]
    fn new(key: &Key) -> Self {
        Session {
            key: FrameKey::new(key),
            tx: 1,
            rx: ReplayWindow::new(),
        }
    }
}

/// Why a frame was not authenticated (counted; never answered).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AuthError {
    /// The tag does not verify, the direction is not the peer's, or no key could check it.
    Failed,
    /// The tag verified but the counter was seen already or is below the window: a replay
    /// (or a HelloAck answering a Hello that is no longer the one in flight).
    Replayed,
}

/// Why a frame could not be sealed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SealError {
    /// No session yet: only a Hello (host) can be sent before one; the host sends Hello first.
    NoSession,
    /// The session's counter reached u32::MAX: set up a new session (Hello) first.
    CounterExhausted,
}

/// What [`LinkAuth::seal`] chose: the key, the direction and the counter of one frame.
#[derive(Debug, Clone, Copy)]
pub struct Seal<'a> {
    /// The key.
    pub key: &'a FrameKey,
    /// The direction byte.
    pub link_id: u8,
    /// The counter.
    pub counter: u32,
}

/// Counters of frames refused by authentication. They saturate.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AuthStats {
    /// Sessions put in force (host: HelloAcks accepted; planner: pending sessions promoted).
    pub sessions: u32,
    /// HelloAcks sent (planner) for verified Hellos, replayed ones included.
    pub hellos: u32,
}

/// The authentication state of one end of a link.
///
/// Host: [`LinkAuth::seal`] of a Hello signs it with K and remembers its seq and nonce_h; a
/// HelloAck that echoes that seq and verifies under the K_s derived from the two nonces puts
/// that session in force (at most once per Hello).
///
/// Planner: a Hello verified under K is answered (the server builds the HelloAck; its
/// [`LinkAuth::seal`] derives K_s from the two nonces and keeps it **pending**); the current
/// session stays in force until a frame verifies under the pending key, which then replaces
/// it. So a replayed old Hello costs a HelloAck, not the real host's session.
#[derive(Debug, Clone)]
pub struct LinkAuth {
    role: Role,
    team: Key,
    team_frames: FrameKey,
    current: Option<Session>,
    pending: Option<Session>,
    /// Host: (seq, nonce_h) of the Hello in flight. Planner: nonce_h of the last verified Hello.
    hello: Option<(u32, [u8; NONCE_LEN])>,
    hellos: u32,
    stats: AuthStats,
}

impl LinkAuth {
    /// One end of a link with team key `team` ([`Key::INSECURE`] for an insecure link).
    pub fn new(role: Role, team: &Key) -> Self {
        LinkAuth {
            role,
            team: team.clone(),
            team_frames: FrameKey::new(team),
            current: None,
            pending: None,
            hello: None,
            hellos: 0,
            stats: AuthStats::default(),
        }
    }

    /// This end's role.
    pub fn role(&self) -> Role {
        self.role
    }

    /// Whether the team key is [`Key::INSECURE`].
    pub fn is_insecure(&self) -> bool {
        self.team.is_insecure()
    }

    /// Whether a session is in force.
    pub fn has_session(&self) -> bool {
        self.current.is_some()
    }

    /// The counters so far.
    pub fn stats(&self) -> AuthStats {
        self.stats
    }

    /// Forgets every session (the peer restarted, or a new link).
    pub fn reset(&mut self) {
        self.current = None;
        self.pending = None;
        self.hello = None;
    }

    /// The planner's nonce for the next HelloAck:
    /// `HMAC-SHA256(K, "vigil nonce" ‖ n ‖ entropy ‖ nonce_h)[..16]`, n the count of nonces
    /// made since boot (u32 LE), `entropy` what the board has (u64 LE: a free-running
    /// counter read when the Hello arrived, a hardware RNG). Unique within a boot by n;
    /// across boots only as unique as `entropy` (SPEC.md §4.1 says per board).
    pub fn planner_nonce(&mut self, entropy: u64, nonce_h: &[u8; NONCE_LEN]) -> [u8; NONCE_LEN] {
        let full = HmacKey::new(&self.team.0).mac(&[
            NONCE_DOMAIN,
            &self.hellos.to_le_bytes(),
            &entropy.to_le_bytes(),
            nonce_h,
        ]);
        self.hellos = self.hellos.wrapping_add(1);
        let mut n = [0u8; NONCE_LEN];
        for (o, f) in n.iter_mut().zip(full) {
            *o = f;
        }
        n
    }

    /// Chooses the key and counter of `msg`, sent with header seq `seq`, and updates the
    /// state: a host's Hello (under K, counter 0) starts a handshake; a planner's HelloAck
    /// derives the pending session and goes under it with counter 0; anything else takes the
    /// current session's next counter (the planner with no session at all signs with K and
    /// counter 0, which no host accepts).
    #[cfg_attr(
        not(feature = "host-side"),
        allow(unused_variables, reason = "seq names the host's Hello")
    )]
    pub fn seal(&mut self, seq: u32, msg: &Message) -> Result<Seal<'_>, SealError> {
        let link_id = self.role.tx_link_id();
        match (self.role, msg) {
            #[cfg(feature = "host-side")]
            (Role::Host, Message::Hello(h)) => {
                self.hello = Some((seq, h.nonce_h));
                Ok(Seal {
                    key: &self.team_frames,
                    link_id,
                    counter: 0,
                })
            }
            #[cfg(feature = "planner-side")]
            (Role::Planner, Message::HelloAck(a)) => {
                let Some((_, nonce_h)) = self.hello else {
                    return Err(SealError::NoSession);
                };
                let pending = self
                    .pending
                    .insert(Session::new(&session_key(&self.team, &nonce_h, &a.nonce_p)));
                self.stats.hellos = self.stats.hellos.saturating_add(1);
                Ok(Seal {
                    key: &pending.key,
                    link_id,
                    counter: 0,
                })
            }
            (role, _) => match self.current.as_mut() {
                Some(s) => {
                    let counter = s.tx;
                    if counter == u32::MAX {
                        return Err(SealError::CounterExhausted);
                    }
                    s.tx += 1;
                    Ok(Seal {
                        key: &s.key,
                        link_id,
                        counter,
                    })
                }
                None if role == Role::Planner => Ok(Seal {
                    key: &self.team_frames,
                    link_id,
                    counter: 0,
                }),
                None => Err(SealError::NoSession),
            },
        }
    }

    /// Judges a received frame whose CRC, version, kind and body passed: `signed` is its bytes
    /// from the tag through the counter, `trailer` its parsed trailer, `header_seq` and `msg`
    /// what it says. On success the frame's counter is recorded (and, on the planner, a
    /// pending session it verified under is promoted).
    #[cfg_attr(
        not(any(feature = "host-side", feature = "planner-side")),
        allow(unused_variables, reason = "header_seq names a handshake's frames")
    )]
    pub fn open(
        &mut self,
        header_seq: u32,
        msg: &Message,
        trailer: &Trailer,
        signed: &[u8],
    ) -> Result<(), AuthError> {
        if trailer.link_id != self.role.rx_link_id() {
            return Err(AuthError::Failed);
        }
        match (self.role, msg) {
            #[cfg(feature = "planner-side")]
            (Role::Planner, Message::Hello(h)) => {
                // Hellos are replayable by design (no window under K): a replayed one costs a
                // HelloAck and a pending session, never the session in force.
                if trailer.counter != 0 || !self.team_frames.verify(signed, &trailer.tag) {
                    return Err(AuthError::Failed);
                }
                self.hello = Some((header_seq, h.nonce_h));
                Ok(())
            }
            #[cfg(feature = "host-side")]
            (Role::Host, Message::HelloAck(a)) => {
                let Some((seq, nonce_h)) = self.hello else {
                    return Err(AuthError::Replayed);
                };
                if trailer.counter != 0 {
                    return Err(AuthError::Failed);
                }
                let session = Session::new(&session_key(&self.team, &nonce_h, &a.nonce_p));
                if !session.key.verify(signed, &trailer.tag) {
                    return Err(AuthError::Failed);
                }
                if header_seq != seq {
                    // A genuine answer to an earlier Hello (a planner slow to start).
                    return Err(AuthError::Replayed);
                }
                self.current = Some(session);
                self.hello = None;
                self.stats.sessions = self.stats.sessions.saturating_add(1);
                Ok(())
            }
            _ => {
                if let Some(s) = self.current.as_mut() {
                    if s.key.verify(signed, &trailer.tag) {
                        return accept(&mut s.rx, trailer.counter);
                    }
                }
                if let Some(p) = self.pending.as_mut() {
                    if p.key.verify(signed, &trailer.tag) {
                        accept(&mut p.rx, trailer.counter)?;
                        self.current = self.pending.take();
                        self.stats.sessions = self.stats.sessions.saturating_add(1);
                        return Ok(());
                    }
                }
                Err(AuthError::Failed)
            }
        }
    }
}

fn accept(w: &mut ReplayWindow, counter: u32) -> Result<(), AuthError> {
    if !w.check(counter) {
        return Err(AuthError::Replayed);
    }
    w.accept(counter);
    Ok(())
}

/// Bytes of a key record ([`key_record`]).
pub const KEY_RECORD_LEN: usize = 44;
/// The first bytes of a key record.
pub const KEY_RECORD_MAGIC: [u8; 4] = *b"VGLK";
/// The key record's format number.
pub const KEY_RECORD_FORMAT: u8 = 1;

/// The record the firmware reads its team key from (its own flash region, written when the
/// board is provisioned; firmware/mcu/README.md):
///
/// ```text
/// offset  size  field
/// 0       4     magic "VGLK"
/// 4       1     format, 1
/// 5       1     key length, 32
/// 6       2     0, 0
/// 8       32    the team key
/// 40      4     CRC-32C of bytes 0..40, little-endian
/// ```
#[allow(clippy::cast_possible_truncation, reason = "KEY_LEN is 32")]
pub fn key_record(key: &Key) -> [u8; KEY_RECORD_LEN] {
    let mut r = [0u8; KEY_RECORD_LEN];
    r[..4].copy_from_slice(&KEY_RECORD_MAGIC);
    r[4] = KEY_RECORD_FORMAT;
    r[5] = KEY_LEN as u8;
    r[8..40].copy_from_slice(&key.0);
    let crc = crate::frame::FRAME_CRC.checksum(&r[..40]);
    r[40..].copy_from_slice(&crc.to_le_bytes());
    r
}

/// Why a key record was not read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyRecordError {
    /// Every byte 0xFF: erased flash, nothing provisioned.
    Erased,
    /// No "VGLK" magic: not a key record.
    NoMagic,
    /// Another format or key length.
    BadFormat,
    /// The CRC does not match: a torn or corrupted write.
    BadCrc,
}

impl KeyRecordError {
    /// What went wrong, in words.
    pub fn as_str(self) -> &'static str {
        match self {
            KeyRecordError::Erased => "erased (no key provisioned)",
            KeyRecordError::NoMagic => "no key record magic",
            KeyRecordError::BadFormat => "unknown key record format",
            KeyRecordError::BadCrc => "key record CRC mismatch",
        }
    }
}

impl core::fmt::Display for KeyRecordError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl crate::describe::Describe for KeyRecordError {
    fn describe(&self, out: &mut dyn crate::describe::Sink) {
        out.text(self.as_str());
    }
}

/// The team key in a [`key_record`].
pub fn read_key_record(r: &[u8; KEY_RECORD_LEN]) -> Result<Key, KeyRecordError> {
    if r.iter().all(|&b| b == 0xFF) {
        return Err(KeyRecordError::Erased);
    }
    if r[..4] != KEY_RECORD_MAGIC {
        return Err(KeyRecordError::NoMagic);
    }
    if r[4] != KEY_RECORD_FORMAT || usize::from(r[5]) != KEY_LEN || r[6..8] != [0, 0] {
        return Err(KeyRecordError::BadFormat);
    }
    let mut crc = [0u8; 4];
    crc.copy_from_slice(&r[40..]);
    if crate::frame::FRAME_CRC.checksum(&r[..40]) != u32::from_le_bytes(crc) {
        return Err(KeyRecordError::BadCrc);
    }
    let mut k = [0u8; KEY_LEN];
    k.copy_from_slice(&r[8..40]);
    Ok(Key(k))
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::format;

    #[test]
    fn the_window_takes_new_counters_once_and_refuses_old_ones() {
        let mut w = ReplayWindow::new();
        assert!(!w.check(0), "counter 0 is the handshake's");
        for c in [1, 2, 5, 4, 3] {
            assert!(w.check(c), "{c}");
            w.accept(c);
            assert!(!w.check(c), "{c} twice");
        }
        assert_eq!(w.top(), 5);
        w.accept(100);
        assert!(!w.check(36), "100 - 64 is outside");
        assert!(w.check(37), "100 - 63 is inside and unseen");
        assert!(!w.check(5));
        w.accept(37);
        assert!(!w.check(37));
        w.accept(u32::MAX);
        assert!(!w.check(u32::MAX));
        assert!(w.check(u32::MAX - 1));
    }

    #[test]
    fn hmac_sha256_matches_rfc_4231_case_2() {
        // RFC 4231 test case 2: key "Jefe", data "what do ya want for nothing?".
        // A key shorter than the block is zero-padded, so "Jefe" and "Jefe" ‖ 0^28 agree.
        let mut key = [0u8; KEY_LEN];
        key[..4].copy_from_slice(b"Jefe");
        let out = hmac_sha256(&key, b"what do ya want for nothing?");
        assert_eq!(
            out,
            [
                0x5b, 0xdc, 0xc1, 0x46, 0xbf, 0x60, 0x75, 0x4e, 0x6a, 0x04, 0x24, 0x26, 0x08, 0x95,
                0x75, 0xc7, 0x5a, 0x00, 0x3f, 0x08, 0x9d, 0x27, 0x39, 0x83, 0x9d, 0xec, 0x58, 0xb9,
                0x64, 0xec, 0x38, 0x43
            ]
        );
    }

    #[test]
    fn a_key_record_round_trips_and_any_damage_is_refused() {
        let k = Key([0xA5; KEY_LEN]);
        let r = key_record(&k);
        assert_eq!(read_key_record(&r), Ok(k));
        assert_eq!(
            read_key_record(&[0xFF; KEY_RECORD_LEN]),
            Err(KeyRecordError::Erased)
        );
        for i in 0..KEY_RECORD_LEN {
            let mut bad = r;
            bad[i] ^= 0x10;
            let want = match i {
                0..4 => KeyRecordError::NoMagic,
                4..8 => KeyRecordError::BadFormat,
                _ => KeyRecordError::BadCrc,
            };
            assert_eq!(read_key_record(&bad), Err(want), "byte {i}");
        }
    }

    #[test]
    fn a_session_counter_never_wraps() {
        let mut host = LinkAuth::new(Role::Host, &Key::INSECURE);
        assert_eq!(
            host.seal(1, &Message::Heartbeat).map(|s| s.counter),
            Err(SealError::NoSession)
        );
        let mut s = Session::new(&Key::INSECURE);
        s.tx = u32::MAX - 1;
        host.current = Some(s);
        let last = host.seal(2, &Message::Heartbeat).map(|s| s.counter);
        assert_eq!(last, Ok(u32::MAX - 1));
        assert_eq!(
            host.seal(3, &Message::Heartbeat).map(|s| s.counter),
            Err(SealError::CounterExhausted)
        );
    }

    #[test]
    fn keys_do_not_print() {
        let k = Key([7; KEY_LEN]);
        assert_eq!(format!("{k:?}"), "Key(..)");
        assert_eq!(format!("{:?}", Key::INSECURE), "Key(insecure)");
    }
}
