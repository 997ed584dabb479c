//! Serial wire protocol between the world (host, simulator) and the vigil planner.
//!
//! The wire format is specified in prose in `SPEC.md`; this crate is its implementation, shared
//! by the firmware (no_std, no alloc) and the host.
//!
//! # Layers
//!
//! | module | holds | in one line |
//! |---|---|---|
//! | [`message`] | [`Message`] and its bodies | typed contents, serde + postcard |
//! | [`units`] | fixed-point helpers | metres ↔ cm, m/s ↔ mm/s, radians ↔ [`Bearing`] |
//! | [`auth`] | [`LinkAuth`], [`Key`] | HMAC-SHA256 tags, session keys, replay windows |
//! | [`frame`] | [`Header`], [`encode_frame`], [`decode_frame`] | tag + seq + payload + auth trailer + CRC-32C, COBS, 0x00 |
//! | [`decoder`] | [`Decoder`] | finds frames in an arbitrary byte stream, counts errors |
//! | [`config`] | [`ConfigSplitter`], [`ConfigAssembler`] | a Config larger than a frame, in chunks |
//! | [`transport`] | [`Transport`] | frames over `embedded_io::Read + Write` |
//! | [`describe`] | [`describe::Describe`], [`describe::Sink`] | error texts and log lines without `core::fmt` |
//!
//! Every byte on the line is untrusted. A frame becomes a message only if its COBS is valid,
//! its CRC-32C matches, its version and kind are known, its payload and auth trailer parse
//! exactly, with no byte left over, within the capacities below, and its HMAC-SHA256 tag and
//! counter pass [`LinkAuth`] (SPEC.md §4.1).
//!
//! # Panic contract
//!
//! No function in this crate panics on any input: not on bytes from the line, not on the
//! values of a message to encode. Errors are returned as small `Copy` enums implementing
//! `Display`. The crate never allocates and has no `unsafe` code.
//!
//! # Capacities
//!
//! Compile-time constants: [`MAX_ROBOTS`], [`MAX_TARGETS`], [`MAX_SENSING_ZONES`],
//! [`MAX_COMM_ZONES`], [`MAX_MEASUREMENTS`]. The largest frame, [`MAX_FRAME_LEN`], is computed
//! from them through postcard's `MaxSize` and checked at compile time to be ≤ 1 KiB.
//!
//! # Using it
//!
//! ```
//! use protocol::{encode_frame, Decoder, FeedResult, Hello, Key, LinkAuth, Message, Role};
//! use protocol::MAX_FRAME_LEN;
//!
//! let team = Key([7; 32]);
//! let (mut host, mut planner) = (LinkAuth::new(Role::Host, &team), LinkAuth::new(Role::Planner, &team));
//! let mut wire = [0u8; MAX_FRAME_LEN];
//! let hello = Message::Hello(Hello::new([1; 16]));
//! let n = encode_frame(&hello, 42, &mut host, &mut wire).unwrap();
//!
//! let mut decoder = Decoder::new();
//! match decoder.feed(&wire[..n], &mut planner) {
//!     FeedResult::Frame { header, message, remaining } => {
//!         assert_eq!(header.seq, 42);
//!         assert_eq!(message, hello);
//!         assert!(remaining.is_empty());
//!     }
//!     other => panic!("{other:?}"),
//! }
//! ```
#![no_std]
#![deny(unsafe_code)]
// The firmware path: no unwrap, expect or panic in library code (tests may).
#![cfg_attr(
    not(test),
    warn(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod auth;
pub mod config;
pub mod decoder;
pub mod describe;
pub mod frame;
pub mod message;
pub mod transport;
pub mod units;
pub mod wire_len;

pub use auth::{Key, LinkAuth, Role};
pub use config::{ChunkError, ConfigAssembler, ConfigSplitter, CONFIG_MAX_CHUNKS, CONFIG_MAX_LEN};
pub use decoder::{Decoder, DecoderStats, FeedResult};
pub use frame::{
    decode_frame, encode_frame, encode_signed, parse_frame, DecodeError, EncodeError, Header,
    MAX_FRAME_LEN,
};
pub use message::{
    BeliefMode, Capacities, CommZone, Command, Config, ConfigAck, ConfigBegin, ConfigChunk,
    ControlCost, Failsafe, FailsafeMode, Features, Hello, HelloAck, JammedPolicy, Kind,
    Measurement, Message, MotionModel, Nack, NackCode, ParkedPolicy, RobotInput, RobotLimits,
    SensingZone, SensorModel, SolverSettings, SpeedLimit, Standoff, Status, TargetPrior, Telemetry,
    TickInput, TickInputError, TickOutput,
};
pub use transport::{RecvError, SendError, Transport};
pub use units::Bearing;

/// The protocol version in every frame header (4 bits, 1..=15) and in Hello / HelloAck.
pub const PROTOCOL_VERSION: u8 = 6;

/// Most robots in a Config or a TickInput (≤ 255: counts and indices are u8 on the wire).
pub const MAX_ROBOTS: usize = 16;
/// Most targets in a Config. At most 8: a TickInput carries one 8-bit target mask per robot.
pub const MAX_TARGETS: usize = 8;
/// Most sensing danger zones in a Config.
pub const MAX_SENSING_ZONES: usize = 4;
/// Most communication danger zones in a Config.
pub const MAX_COMM_ZONES: usize = 4;
/// Most measurements in a TickInput: every robot measures every target.
pub const MAX_MEASUREMENTS: usize = MAX_ROBOTS * MAX_TARGETS;
/// Data bytes per Config chunk (the last chunk may be shorter).
pub const CONFIG_CHUNK_LEN: usize = 512;
/// Longest Nack detail, bytes of UTF-8.
pub const NACK_DETAIL_LEN: usize = 64;

const _: () = assert!(MAX_ROBOTS <= 255 && MAX_TARGETS <= 8 && PROTOCOL_VERSION < 16);
// Counts and indices travel as u8 (Capacities, measurement indices in errors), the chunk
// length as u16: the `as` casts of these constants are exact.
const _: () = assert!(MAX_SENSING_ZONES <= u8::MAX as usize);
const _: () = assert!(MAX_COMM_ZONES <= u8::MAX as usize);
const _: () = assert!(MAX_MEASUREMENTS <= u8::MAX as usize);
const _: () = assert!(CONFIG_CHUNK_LEN <= u16::MAX as usize);

#[cfg(test)]
#[allow(
    clippy::cast_possible_truncation,
    reason = "test data: indices below the capacities"
)]
mod budget {
    //! The per-tick line budget of `SPEC.md`, "Budget".
    use super::*;
    use units::{cm_from_m, mm_s_from_mps, range_cm_from_m};

    /// 115 200 baud, 8N1: 10 bits per byte; 15 % of a 100 ms tick (SPEC.md, "Budget"; 12.5 %
    /// until version 4, whose auth trailer costs 11 bytes per tick frame).
    const BUDGET_BITS: usize = 115_200 * 15 / 100 / 10;

    fn example() -> (TickInput, TickOutput) {
        let pos = [(3.2, -4.5), (12.7, 8.1), (-15.3, 2.2), (6.6, -18.9)];
        let targets = [(5.0f32, 5.0f32), (-8.0, -10.0)];
        let mut input = TickInput {
            time_ms: 95_300,
            ..TickInput::default()
        };
        for (r, &(x, y)) in pos.iter().enumerate() {
            input
                .robots
                .push(RobotInput {
                    pos_cm: [cm_from_m(x), cm_from_m(y)],
                    vel_mm_s: [-1000, 1000],
                    sensor_ok: r != 2,
                    link_ok: true,
                })
                .unwrap();
            for (t, &(tx, ty)) in targets.iter().enumerate() {
                let (dx, dy) = (tx - x, ty - y);
                input
                    .measurements
                    .push(Measurement {
                        robot: r as u8,
                        target: t as u8,
                        range_cm: range_cm_from_m(libm::sqrtf(dx * dx + dy * dy)),
                        bearing: Bearing::from_rad(libm::atan2f(dy, dx)),
                    })
                    .unwrap();
            }
        }
        let mut output = TickOutput {
            commands: heapless::Vec::new(),
            telemetry: Telemetry {
                status: Status::IterationLimit,
                iterations: 50,
                objective: 12.34,
                trace: heapless::Vec::from_slice(&[0.81, 1.27]).unwrap(),
                // 10 ms at 168 MHz.
                cost: 1_680_000,
            },
        };
        for (vx, vy) in [(1.5, -1.5), (0.73, -1.2), (-1.5, 0.4), (1.1, 1.5)] {
            output
                .commands
                .push(Command {
                    vel_mm_s: [mm_s_from_mps(vx), mm_s_from_mps(vy)],
                })
                .unwrap();
        }
        (input, output)
    }

    #[test]
    fn four_robots_two_targets_fit_15_percent_of_a_100ms_tick() {
        let (input, output) = example();
        assert_eq!(input.measurements.len(), 8);
        let mut buf = [0u8; MAX_FRAME_LEN];
        let tick_seq = 953;
        // In a session: the host's counter after its Hello (0), ConfigBegin and 2 chunks and
        // 953 ticks; the planner's after its HelloAck (0), ConfigAck and 952 TickOutputs.
        let key = auth::FrameKey::new(&Key([0x5A; 32]));
        let input = Message::TickInput(input);
        let n_in = encode_signed(&input, tick_seq, &key, 0, 956, &mut buf).unwrap();
        let output = Message::TickOutput(output);
        let n_out = encode_signed(&output, tick_seq, &key, 1, 954, &mut buf).unwrap();
        // Exact counts, framing included (SPEC.md, "Budget"): a change of the format that moves
        // them must update the spec.
        assert_eq!(n_in, 92, "TickInput bytes");
        assert_eq!(n_out, 55, "TickOutput bytes");
        assert!((n_in + n_out) * 10 <= BUDGET_BITS, "{} bytes", n_in + n_out);
    }
}
