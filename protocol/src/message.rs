//! Message layer: the typed contents of a frame's payload.
//!
//! Each message body is a plain struct serialised with postcard. The message kind is not part of
//! the payload: it travels in the frame header (see [`crate::frame`]), so a [`Message`] is
//! encoded as the body of its variant alone.
//!
//! Structural integrity only: this layer guarantees that a decoded message fits the capacities
//! and is internally consistent (a measurement names a robot that is in the same tick, no
//! duplicate measurement). Whether a value makes sense (NaN, a covariance that is not positive
//! definite, ε out of range) is for the planner to judge.
//!
//! Panic contract: nothing here panics on any input.

use heapless::{String, Vec};
use postcard::experimental::max_size::MaxSize;
use serde::de::{self, SeqAccess, Visitor};
use serde::ser::{self, SerializeTuple};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::auth::NONCE_LEN;
use crate::units::Bearing;
use crate::{
    CONFIG_CHUNK_LEN, MAX_COMM_ZONES, MAX_MEASUREMENTS, MAX_ROBOTS, MAX_SENSING_ZONES, MAX_TARGETS,
    NACK_DETAIL_LEN, PROTOCOL_VERSION,
};

/// The message kind, carried in the low nibble of the frame header's first byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Kind {
    /// Host → planner: start of a session.
    Hello = 0,
    /// Planner → host: answer to [`Kind::Hello`], with the planner's capacities.
    HelloAck = 1,
    /// Host → planner: announces a chunked Config transfer.
    ConfigBegin = 2,
    /// Host → planner: one numbered piece of a serialised Config.
    ConfigChunk = 3,
    /// Host → planner: one tick's robot states and measurements.
    TickInput = 4,
    /// Planner → host: one tick's commands and telemetry.
    TickOutput = 5,
    /// Either way: a request was refused.
    Nack = 6,
    /// Either way: liveness, no body.
    Heartbeat = 7,
    /// Planner → host: the Config just transferred was validated and applied.
    ConfigAck = 8,
}

impl Kind {
    /// All kinds, in code order.
    pub const ALL: [Kind; 9] = [
        Kind::Hello,
        Kind::HelloAck,
        Kind::ConfigBegin,
        Kind::ConfigChunk,
        Kind::TickInput,
        Kind::TickOutput,
        Kind::Nack,
        Kind::Heartbeat,
        Kind::ConfigAck,
    ];

    /// The kind with this code, if any.
    pub fn from_code(code: u8) -> Option<Kind> {
        Kind::ALL.get(usize::from(code)).copied()
    }

    /// The 4-bit code on the wire.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Whether the end `role` receives frames of this kind (SPEC.md §3's direction column):
    /// the planner Hello, ConfigBegin, ConfigChunk, TickInput; the host HelloAck, TickOutput,
    /// ConfigAck; both Nack and Heartbeat. A receiver drops any other kind as
    /// [`crate::DecodeError::UnknownKind`], before parsing its body.
    pub fn received_by(self, role: crate::auth::Role) -> bool {
        use crate::auth::Role;
        match self {
            Kind::Nack | Kind::Heartbeat => true,
            Kind::Hello | Kind::ConfigBegin | Kind::ConfigChunk | Kind::TickInput => {
                role == Role::Planner
            }
            Kind::HelloAck | Kind::TickOutput | Kind::ConfigAck => role == Role::Host,
        }
    }

    /// The largest postcard payload a message of this kind can have, in bytes.
    pub const fn max_payload_len(self) -> usize {
        match self {
            Kind::Hello => Hello::POSTCARD_MAX_SIZE,
            Kind::HelloAck => HelloAck::POSTCARD_MAX_SIZE,
            Kind::ConfigBegin => ConfigBegin::POSTCARD_MAX_SIZE,
            Kind::ConfigChunk => ConfigChunk::POSTCARD_MAX_SIZE,
            Kind::TickInput => TickInput::POSTCARD_MAX_SIZE,
            Kind::TickOutput => TickOutput::POSTCARD_MAX_SIZE,
            Kind::Nack => Nack::POSTCARD_MAX_SIZE,
            Kind::Heartbeat => 0,
            Kind::ConfigAck => ConfigAck::POSTCARD_MAX_SIZE,
        }
    }
}

/// Every message of the protocol.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)] // Sized for the MCU: no alloc, one message in flight.
pub enum Message {
    /// See [`Hello`].
    Hello(Hello),
    /// See [`HelloAck`].
    HelloAck(HelloAck),
    /// See [`ConfigBegin`].
    ConfigBegin(ConfigBegin),
    /// See [`ConfigChunk`].
    ConfigChunk(ConfigChunk),
    /// See [`TickInput`].
    TickInput(TickInput),
    /// See [`TickOutput`].
    TickOutput(TickOutput),
    /// See [`Nack`].
    Nack(Nack),
    /// Liveness; the header's sequence number is the only content.
    Heartbeat,
    /// See [`ConfigAck`].
    ConfigAck(ConfigAck),
}

impl Message {
    /// The kind that goes in the header.
    pub fn kind(&self) -> Kind {
        match self {
            Message::Hello(_) => Kind::Hello,
            Message::HelloAck(_) => Kind::HelloAck,
            Message::ConfigBegin(_) => Kind::ConfigBegin,
            Message::ConfigChunk(_) => Kind::ConfigChunk,
            Message::TickInput(_) => Kind::TickInput,
            Message::TickOutput(_) => Kind::TickOutput,
            Message::Nack(_) => Kind::Nack,
            Message::Heartbeat => Kind::Heartbeat,
            Message::ConfigAck(_) => Kind::ConfigAck,
        }
    }

    /// Serialises the body into `buf`; returns the number of bytes written. A kind of the side
    /// this build leaves out (features `host-side`, `planner-side`) is refused.
    pub(crate) fn write_payload(&self, buf: &mut [u8]) -> Result<usize, postcard::Error> {
        let used = match self {
            #[cfg(feature = "host-side")]
            Message::Hello(m) => postcard::to_slice(m, buf)?.len(),
            #[cfg(feature = "host-side")]
            Message::ConfigBegin(m) => postcard::to_slice(m, buf)?.len(),
            #[cfg(feature = "host-side")]
            Message::ConfigChunk(m) => postcard::to_slice(m, buf)?.len(),
            #[cfg(feature = "host-side")]
            Message::TickInput(m) => postcard::to_slice(m, buf)?.len(),
            #[cfg(feature = "planner-side")]
            Message::HelloAck(m) => postcard::to_slice(m, buf)?.len(),
            #[cfg(feature = "planner-side")]
            Message::TickOutput(m) => postcard::to_slice(m, buf)?.len(),
            #[cfg(feature = "planner-side")]
            Message::ConfigAck(m) => postcard::to_slice(m, buf)?.len(),
            Message::Nack(m) => postcard::to_slice(m, buf)?.len(),
            Message::Heartbeat => 0,
            #[allow(
                unreachable_patterns,
                reason = "reached only without one of the features"
            )]
            _ => return Err(postcard::Error::SerializeBufferFull),
        };
        Ok(used)
    }

    /// Parses a body of the given kind from the front of `bytes` (a kind of the side this build
    /// leaves out is refused); returns it and the bytes
    /// after it (the frame's auth trailer, which the caller must then consume exactly, so that
    /// one frame has exactly one meaning).
    pub(crate) fn read_payload(
        kind: Kind,
        bytes: &[u8],
    ) -> Result<(Message, &[u8]), postcard::Error> {
        // Never inlined, and the message built in the return value: each kind's parse then has
        // a frame of its own, one at a time, and the result is written where the caller wants
        // it. (On the MCU, with every kind's body inlined here, this frame was the receive path's
        // largest: docs/PERFORMANCE.md, “Firmware under QEMU”.)
        #[inline(never)]
        fn take<'a, T: Deserialize<'a>>(
            bytes: &'a [u8],
            wrap: fn(T) -> Message,
        ) -> Result<(Message, &'a [u8]), postcard::Error> {
            let (value, rest) = postcard::take_from_bytes::<T>(bytes)?;
            Ok((wrap(value), rest))
        }
        match kind {
            #[cfg(feature = "planner-side")]
            Kind::Hello => take(bytes, Message::Hello),
            #[cfg(feature = "planner-side")]
            Kind::ConfigBegin => take(bytes, Message::ConfigBegin),
            #[cfg(feature = "planner-side")]
            Kind::ConfigChunk => take(bytes, Message::ConfigChunk),
            #[cfg(feature = "planner-side")]
            Kind::TickInput => take(bytes, Message::TickInput),
            #[cfg(feature = "host-side")]
            Kind::HelloAck => take(bytes, Message::HelloAck),
            #[cfg(feature = "host-side")]
            Kind::TickOutput => take(bytes, Message::TickOutput),
            #[cfg(feature = "host-side")]
            Kind::ConfigAck => take(bytes, Message::ConfigAck),
            Kind::Nack => take(bytes, Message::Nack),
            Kind::Heartbeat => Ok((Message::Heartbeat, bytes)),
            #[allow(
                unreachable_patterns,
                reason = "reached only without one of the features"
            )]
            _ => Err(postcard::Error::DeserializeBadEncoding),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Session

/// Host → planner: opens a session. The planner answers [`HelloAck`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Hello {
    /// The protocol version the host speaks.
    pub protocol_version: u8,
    /// The host's fresh random nonce for this session's key (SPEC.md §4.1).
    pub nonce_h: [u8; NONCE_LEN],
}

impl Hello {
    /// A Hello of this protocol version with the host's nonce.
    pub fn new(nonce_h: [u8; NONCE_LEN]) -> Self {
        Hello {
            protocol_version: PROTOCOL_VERSION,
            nonce_h,
        }
    }
}

/// Planner → host: the answer to [`Hello`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct HelloAck {
    /// The protocol version the planner speaks.
    pub protocol_version: u8,
    /// What the planner can hold.
    pub capacities: Capacities,
    /// Which optional planner features its build has (protocol version 6).
    pub features: Features,
    /// The planner's nonce for this session's key (SPEC.md §4.1).
    pub nonce_p: [u8; NONCE_LEN],
}

/// The planner's compile-time capacities, as announced in [`HelloAck`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Capacities {
    /// Robots per Config / tick.
    pub max_robots: u8,
    /// Targets per Config.
    pub max_targets: u8,
    /// Sensing danger zones per Config.
    pub max_sensing_zones: u8,
    /// Communication danger zones per Config.
    pub max_comm_zones: u8,
    /// Longest frame on the wire, delimiter included, in bytes.
    pub max_frame_len: u16,
    /// Data bytes per [`ConfigChunk`] (all chunks but the last are this long).
    pub config_chunk_len: u16,
}

impl Capacities {
    /// The capacities this build of the crate was compiled with.
    #[allow(
        clippy::cast_possible_truncation,
        reason = "each capacity is const-asserted to fit (lib.rs; MAX_FRAME_LEN ≤ 1024 in frame.rs)"
    )]
    pub const THIS: Capacities = Capacities {
        max_robots: MAX_ROBOTS as u8,
        max_targets: MAX_TARGETS as u8,
        max_sensing_zones: MAX_SENSING_ZONES as u8,
        max_comm_zones: MAX_COMM_ZONES as u8,
        max_frame_len: crate::MAX_FRAME_LEN as u16,
        config_chunk_len: CONFIG_CHUNK_LEN as u16,
    };
}

/// The optional planner features a build has, as announced in [`HelloAck`]: a planner built
/// without one plans a Config that asks for it as if it had not (SPEC.md §5.1), so the host
/// must know. One byte each on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Features {
    /// The attack-informed zone belief: without it, [`BeliefMode::Posterior`] plans as
    /// [`BeliefMode::Prior`].
    pub belief: bool,
    /// The jammed robot's rescue and the parked robot's leash: without it,
    /// [`JammedPolicy::Rescue`] plans as [`JammedPolicy::Ignore`] and [`ParkedPolicy::Pull`] as
    /// [`ParkedPolicy::Stay`].
    pub rescue: bool,
    /// The safe constraint screening (a speed-up outside the paper's limits; it changes the
    /// solver's path, not the problem).
    pub screening: bool,
}

impl Features {
    /// Every feature.
    pub const ALL: Features = Features {
        belief: true,
        rescue: true,
        screening: true,
    };
    /// None (the MCU images' before the zone belief fitted).
    pub const NONE: Features = Features {
        belief: false,
        rescue: false,
        screening: false,
    };
}

/// Planner → host: the answer to the last [`ConfigChunk`] of a transfer, once the Config
/// passed the planner's validation and replaced the previous one. The header's seq echoes the
/// chunk's. A Config that fails validation is answered with a [`Nack`] instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct ConfigAck {
    /// CRC-32C of the applied Config's bytes, as announced in its [`ConfigBegin`].
    pub crc32: u32,
}

// ---------------------------------------------------------------------------------------------
// Config

/// Everything the planner needs. SI units, f32 on the wire.
///
/// Too large for one frame at capacity: it travels as a [`ConfigBegin`] and numbered
/// [`ConfigChunk`]s (see [`crate::config`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct Config {
    /// Tick period, s.
    pub dt_s: f32,
    /// What a robot can do: its speed and acceleration bounds and its standoff from targets.
    pub limits: RobotLimits,
    /// Workspace box (x_min, y_min, x_max, y_max), m; `None` for unbounded.
    pub workspace: Option<[f32; 4]>,
    /// Weight of the covariance trace in the objective (w1, eq. 14a).
    pub w_trace: f32,
    /// Weight of the control effort in the objective (w2, eq. 14a).
    pub w_control: f32,
    /// Weight of the velocity change ‖u − u_prev‖² in the objective (w3; 0 for none).
    pub w_smooth: f32,
    /// Weight of a reversal of the direction of travel in the objective (w4; 0 for none).
    pub w_reverse: f32,
    /// How control effort is measured (with the norm's smoothing η).
    pub control: ControlCost,
    /// Range/bearing sensor noise model.
    pub sensor: SensorModel,
    /// Target motion model.
    pub motion: MotionModel,
    /// Process noise intensity q.
    pub process_noise: f32,
    /// Number of robots in the team (≤ [`MAX_ROBOTS`]).
    pub n_robots: u8,
    /// Targets' initial estimates.
    #[serde(with = "crate::wire_len")]
    pub targets: Vec<TargetPrior, MAX_TARGETS>,
    /// Sensing danger zones (eq. 10–11).
    #[serde(with = "crate::wire_len")]
    pub sensing_zones: Vec<SensingZone, MAX_SENSING_ZONES>,
    /// Communication danger zones (eq. 12–13).
    #[serde(with = "crate::wire_len")]
    pub comm_zones: Vec<CommZone, MAX_COMM_ZONES>,
    /// Inter-robot communication range, m.
    pub comm_range_m: f32,
    /// Minimum distance between two robots, m.
    pub min_separation_m: f32,
    /// Solver limits.
    pub solver: SolverSettings,
    /// Which zone centre the chance constraints plan with (protocol version 5).
    pub belief: BeliefMode,
    /// How the planner treats a robot whose link was jammed (`link_ok = false` in its
    /// [`RobotInput`]).
    pub jammed: JammedPolicy,
    /// How the planner treats a robot that came to rest.
    pub parked: ParkedPolicy,
}

/// How the planner treats a robot that came to rest (its reported speed below 0.05 m/s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum ParkedPolicy {
    /// As every other robot (the paper's).
    Stay,
    /// Leash it to its nearest target's estimate at the distance it had when it came to rest.
    Pull,
}

/// How the planner treats a robot reported jammed (`link_ok = false`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum JammedPolicy {
    /// Plan it as every other robot (the paper's).
    Ignore,
    /// Plan it as standing still, out of the objective's measurements, and pull its
    /// neighbours in to shrink its c* (eq. 6).
    Rescue,
}

/// A robot's limits, the same for every robot of the team.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct RobotLimits {
    /// The bound on a robot's velocity command.
    pub speed: SpeedLimit,
    /// a_max, m/s²: ‖u − u_prev‖ ≤ a_max·dt, with u_prev the velocity the robot reports in its
    /// [`RobotInput`]; `None` for no bound (the paper's).
    pub accel_mps2: Option<f32>,
    /// The chance-constrained standoff from every target; `None` for none (the paper's).
    pub standoff: Option<Standoff>,
    /// What a robot does on a tick without a valid command (jammed, or no answer).
    pub failsafe: Failsafe,
}

/// A robot's failsafe: what it does on board on a tick without a valid command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Failsafe {
    /// Hold, or retreat from the zone means.
    pub mode: FailsafeMode,
    /// k ≥ 1: a robot retreats from its k-th tick in a row without a command.
    pub after_ticks: u8,
}

/// Hold or retreat (SPEC.md §5.2, "The robot's failsafe").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum FailsafeMode {
    /// Stop and hold position (the paper's).
    Hold,
    /// Move away from the Config's zone means, within the speed and acceleration bounds.
    Retreat,
}

/// The bound on a robot's velocity command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub enum SpeedLimit {
    /// The paper's per-axis box: |u_x|, |u_y| ≤ u_max, m/s.
    Box {
        /// u_max, m/s.
        u_max_mps: f32,
    },
    /// A norm bound: ‖u‖ ≤ v_max, m/s.
    Norm {
        /// v_max, m/s.
        v_max_mps: f32,
    },
}

/// Each robot's next position keeps a distance d_s from every target's estimate:
/// P(‖y_i − x_target‖ ≤ d_s) ≤ ε_s, built like eq. 11 on the target's predicted estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct Standoff {
    /// d_s, m.
    pub distance_m: f32,
    /// ε_s ∈ (0, 0.5): the allowed probability of being within d_s.
    pub eps: f32,
}

/// How control effort enters the objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub enum ControlCost {
    /// Σ‖u‖ as in eq. 14a, smoothed as Σ√(‖u‖² + η²) so that it is differentiable at rest.
    Norm {
        /// η, m/s.
        eta: f32,
    },
    /// Σ‖u‖².
    Squared,
}

/// Target motion model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum MotionModel {
    /// State (x, y, vx, vy), constant velocity plus white acceleration noise.
    ConstantVelocity,
    /// Position random walk; the velocity part of the state is unused.
    RandomWalk,
}

/// Which zone centre the chance constraints plan with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum BeliefMode {
    /// The Config's prior N(μ, Σ) (the paper).
    Prior,
    /// The prior and the belief conditioned on the reported attacks: each zone's constraint
    /// implies both.
    Posterior,
}

/// Range/bearing sensor noise model parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct SensorModel {
    /// Range noise peak.
    pub range_peak: f32,
    /// Range noise shape.
    pub range_shape: f32,
    /// Bearing noise peak.
    pub bearing_peak: f32,
    /// Bearing noise shape.
    pub bearing_shape: f32,
}

/// One target's initial estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct TargetPrior {
    /// Mean (x, y, vx, vy) in m and m/s.
    pub mean: [f32; 4],
    /// Upper triangle of the 4×4 covariance, row by row:
    /// (00, 01, 02, 03, 11, 12, 13, 22, 23, 33).
    pub cov: [f32; 10],
}

/// A disk-shaped sensing danger zone with an uncertain centre (eq. 10–11).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct SensingZone {
    /// Mean of the hostile sensor's position, m.
    pub mean: [f32; 2],
    /// Its covariance (xx, xy, yy), m².
    pub cov: [f32; 3],
    /// Zone radius r_l, m.
    pub radius_m: f32,
    /// Allowed probability of entering, ε1.
    pub eps: f32,
}

/// A communication danger zone around an uncertain jammer (eq. 12–13).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct CommZone {
    /// Mean of the jammer's position, m.
    pub mean: [f32; 2],
    /// Its covariance (xx, xy, yy), m².
    pub cov: [f32; 3],
    /// Signal-to-jamming threshold δ2.
    pub delta: f32,
    /// Confidence level ε2.
    pub eps: f32,
}

/// Solver limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct SolverSettings {
    /// Iteration limit per tick.
    pub max_iterations: u16,
    /// KKT-residual tolerance; `None`: the planner's default for its scalar type.
    pub tolerance: Option<f32>,
}

/// Host → planner: announces a Config transfer of `chunk_count` chunks carrying `total_len`
/// bytes of serialised [`Config`], whose CRC-32 is `crc32`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct ConfigBegin {
    /// Length of the serialised Config, bytes.
    pub total_len: u16,
    /// Number of chunks that follow, `ceil(total_len / CONFIG_CHUNK_LEN)`.
    pub chunk_count: u8,
    /// CRC-32C (Castagnoli, the frame CRC's parameters) of the serialised Config.
    pub crc32: u32,
}

/// Host → planner: chunk `index` (from 0) of the serialised Config.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct ConfigChunk {
    /// Position of this chunk, 0-based.
    pub index: u8,
    /// `CONFIG_CHUNK_LEN` bytes, or the remainder for the last chunk.
    #[serde(with = "crate::wire_len")]
    pub data: Vec<u8, CONFIG_CHUNK_LEN>,
}

// ---------------------------------------------------------------------------------------------
// Tick

/// One robot's state in a [`TickInput`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RobotInput {
    /// Position (x, y), cm (see [`crate::units::cm_from_m`]).
    pub pos_cm: [i32; 2],
    /// The velocity the robot has now (x, y), mm/s (see [`crate::units::mm_s_from_mps`]): the
    /// u_prev of the acceleration bound. Zero after a stop, whatever it was last commanded.
    pub vel_mm_s: [i16; 2],
    /// The robot's sensor works this tick.
    pub sensor_ok: bool,
    /// The robot's link worked last tick (it was not jammed). Carried for the planner's
    /// attack-informed zone belief ([`BeliefMode::Posterior`]).
    pub link_ok: bool,
}

/// One range/bearing measurement of a target by a robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Measurement {
    /// Index of the measuring robot in [`TickInput::robots`].
    pub robot: u8,
    /// Index of the target, `< MAX_TARGETS`.
    pub target: u8,
    /// Range, cm (see [`crate::units::range_cm_from_m`]).
    pub range_cm: u16,
    /// Bearing in the world frame.
    pub bearing: Bearing,
}

/// Host → planner: one tick. Its sequence number is the frame header's.
///
/// On the wire the measurements are grouped under the robot that took them (see `SPEC.md`), so
/// a decoded `TickInput` lists them sorted by (robot, target); an encoder accepts any order.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TickInput {
    /// The world's time, ms since the start of the run.
    pub time_ms: u32,
    /// Robot states, in robot order.
    pub robots: Vec<RobotInput, MAX_ROBOTS>,
    /// This tick's measurements.
    pub measurements: Vec<Measurement, MAX_MEASUREMENTS>,
}

/// Why a [`TickInput`] cannot be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TickInputError {
    /// A measurement names a robot index not in `robots`.
    RobotOutOfRange {
        /// Index into `measurements`.
        measurement: u8,
    },
    /// A measurement names a target `>= MAX_TARGETS`.
    TargetOutOfRange {
        /// Index into `measurements`.
        measurement: u8,
    },
    /// Two measurements for the same (robot, target).
    Duplicate {
        /// Index into `measurements` of the second one.
        measurement: u8,
    },
}

impl core::fmt::Display for TickInputError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TickInputError::RobotOutOfRange { measurement } => {
                write!(f, "measurements[{measurement}].robot: no such robot")
            }
            TickInputError::TargetOutOfRange { measurement } => {
                write!(f, "measurements[{measurement}].target: exceeds MAX_TARGETS")
            }
            TickInputError::Duplicate { measurement } => {
                write!(f, "measurements[{measurement}]: duplicate (robot, target)")
            }
        }
    }
}

impl core::error::Error for TickInputError {}

/// Bits of the per-robot word: two flags and the target mask; the bits above must be zero.
#[allow(
    clippy::cast_possible_truncation,
    reason = "MAX_TARGETS ≤ 8 (const-asserted in lib.rs)"
)]
const ROBOT_WORD_BITS: u32 = 2 + MAX_TARGETS as u32;
/// The per-robot word is below 2^14, so its varint takes at most 2 bytes.
const ROBOT_WORD_MAX_LEN: usize = 2;
const _: () = assert!(ROBOT_WORD_BITS <= 14);

impl TickInput {
    /// For each robot, the bit mask of the targets it measured; checks the structure.
    #[allow(
        clippy::cast_possible_truncation,
        reason = "i < measurements.len() ≤ MAX_MEASUREMENTS ≤ u8::MAX (const-asserted in lib.rs)"
    )]
    pub fn target_masks(&self) -> Result<[u8; MAX_ROBOTS], TickInputError> {
        let mut masks = [0u8; MAX_ROBOTS];
        for (i, m) in self.measurements.iter().enumerate() {
            let measurement = i as u8;
            if usize::from(m.robot) >= self.robots.len() {
                return Err(TickInputError::RobotOutOfRange { measurement });
            }
            if usize::from(m.target) >= MAX_TARGETS {
                return Err(TickInputError::TargetOutOfRange { measurement });
            }
            let bit = 1u8 << m.target;
            let Some(mask) = masks.get_mut(usize::from(m.robot)) else {
                return Err(TickInputError::RobotOutOfRange { measurement });
            };
            if *mask & bit != 0 {
                return Err(TickInputError::Duplicate { measurement });
            }
            *mask |= bit;
        }
        Ok(masks)
    }

    /// Sorts the measurements by (robot, target), the order in which they are decoded.
    pub fn sort_measurements(&mut self) {
        self.measurements
            .sort_unstable_by_key(|m| (m.robot, m.target));
    }
}

impl Serialize for TickInput {
    #[allow(
        clippy::cast_possible_truncation,
        reason = "robots.len() ≤ MAX_ROBOTS ≤ 255 and MAX_TARGETS ≤ 8 (const-asserted in lib.rs)"
    )]
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let masks = self.target_masks().map_err(ser::Error::custom)?;
        // A flat tuple: postcard writes no length for it; the reader knows the shape from the
        // robot count and the per-robot masks.
        let elements = 2 + 5 * self.robots.len() + 2 * self.measurements.len();
        let mut t = s.serialize_tuple(elements)?;
        t.serialize_element(&self.time_ms)?;
        t.serialize_element(&(self.robots.len() as u8))?;
        for ((r, robot), &mask) in self.robots.iter().enumerate().zip(masks.iter()) {
            let word = u16::from(robot.sensor_ok)
                | (u16::from(robot.link_ok) << 1)
                | (u16::from(mask) << 2);
            t.serialize_element(&robot.pos_cm[0])?;
            t.serialize_element(&robot.pos_cm[1])?;
            t.serialize_element(&robot.vel_mm_s[0])?;
            t.serialize_element(&robot.vel_mm_s[1])?;
            t.serialize_element(&word)?;
            for target in 0..MAX_TARGETS as u8 {
                if mask & (1 << target) == 0 {
                    continue;
                }
                let m = self
                    .measurements
                    .iter()
                    .find(|m| usize::from(m.robot) == r && m.target == target)
                    .ok_or_else(|| ser::Error::custom("measurement vanished"))?;
                t.serialize_element(&m.range_cm)?;
                t.serialize_element(&m.bearing)?;
            }
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for TickInput {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = TickInput;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str("a TickInput")
            }
            #[allow(
                clippy::cast_possible_truncation,
                reason = "word < 2^ROBOT_WORD_BITS ≤ 2^10 (checked), so word >> 2 < 2^8; \
                          MAX_TARGETS ≤ 8 (const-asserted in lib.rs)"
            )]
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<TickInput, A::Error> {
                fn next<'de, T: Deserialize<'de>, A: SeqAccess<'de>>(
                    seq: &mut A,
                ) -> Result<T, A::Error> {
                    seq.next_element()?
                        .ok_or_else(|| de::Error::custom("TickInput truncated"))
                }
                let mut out = TickInput {
                    time_ms: next(&mut seq)?,
                    ..TickInput::default()
                };
                let n: u8 = next(&mut seq)?;
                if usize::from(n) > MAX_ROBOTS {
                    return Err(de::Error::custom("TickInput: too many robots"));
                }
                for r in 0..n {
                    let x: i32 = next(&mut seq)?;
                    let y: i32 = next(&mut seq)?;
                    let vx: i16 = next(&mut seq)?;
                    let vy: i16 = next(&mut seq)?;
                    let word: u16 = next(&mut seq)?;
                    if u32::from(word) >> ROBOT_WORD_BITS != 0 {
                        return Err(de::Error::custom("TickInput: reserved robot bits set"));
                    }
                    let robot = RobotInput {
                        pos_cm: [x, y],
                        vel_mm_s: [vx, vy],
                        sensor_ok: word & 1 != 0,
                        link_ok: word & 2 != 0,
                    };
                    out.robots
                        .push(robot)
                        .map_err(|_| de::Error::custom("TickInput: too many robots"))?;
                    let mask = (word >> 2) as u8;
                    for target in 0..MAX_TARGETS as u8 {
                        if mask & (1 << target) == 0 {
                            continue;
                        }
                        let m = Measurement {
                            robot: r,
                            target,
                            range_cm: next(&mut seq)?,
                            bearing: next(&mut seq)?,
                        };
                        out.measurements
                            .push(m)
                            .map_err(|_| de::Error::custom("TickInput: too many measurements"))?;
                    }
                }
                Ok(out)
            }
        }
        // The true length is only known while reading; postcard does not check it.
        d.deserialize_tuple(usize::MAX, V)
    }
}

impl MaxSize for TickInput {
    const POSTCARD_MAX_SIZE: usize = u32::POSTCARD_MAX_SIZE
        + u8::POSTCARD_MAX_SIZE
        + MAX_ROBOTS
            * (2 * i32::POSTCARD_MAX_SIZE + 2 * i16::POSTCARD_MAX_SIZE + ROBOT_WORD_MAX_LEN)
        + MAX_MEASUREMENTS * (u16::POSTCARD_MAX_SIZE + Bearing::POSTCARD_MAX_SIZE);
}

/// One robot's velocity command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, MaxSize)]
pub struct Command {
    /// Velocity (vx, vy), mm/s, quantised toward zero (see [`crate::units::mm_s_from_mps`]).
    pub vel_mm_s: [i16; 2],
}

/// Outcome of one tick's solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[repr(u8)]
pub enum Status {
    /// Converged within tolerance.
    Solved = 0,
    /// Hit `max_iterations`; the commands are the best feasible iterate.
    IterationLimit = 1,
    /// No feasible point found; the commands are a safe fallback.
    Infeasible = 2,
    /// The solver's line search could make no progress at this precision (or its barrier
    /// value was not finite); the commands are the best feasible iterate, as for
    /// `IterationLimit`.
    Stalled = 3,
    /// A non-finite value in the computation: the commands are the best feasible iterate
    /// found before it, or, when the problem itself is not finite, every robot stopped (zero
    /// clamped into the box). Always finite and within bounds.
    NumericalFault = 4,
    /// The tick's work budget (from dt and the board's speed) ran out before the solver
    /// converged; the commands are the best feasible iterate, as for `IterationLimit`
    /// (version 4).
    BudgetExhausted = 5,
}

/// Per-tick telemetry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct Telemetry {
    /// Solve outcome.
    pub status: Status,
    /// Solver iterations used.
    pub iterations: u16,
    /// Objective value (eq. 14a).
    pub objective: f32,
    /// Trace of each target's predicted covariance, in target order.
    #[serde(with = "crate::wire_len")]
    pub trace: Vec<f32, MAX_TARGETS>,
    /// The tick's cost: CPU cycles on the MCU, µs on the host.
    pub cost: u32,
}

/// Planner → host: answer to the TickInput whose sequence number the header echoes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct TickOutput {
    /// One command per robot, in robot order.
    #[serde(with = "crate::wire_len")]
    pub commands: Vec<Command, MAX_ROBOTS>,
    /// How the tick went.
    pub telemetry: Telemetry,
}

// ---------------------------------------------------------------------------------------------
// Errors on the line

/// Why a request was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
#[repr(u8)]
pub enum NackCode {
    /// A Config field failed validation; the detail names it.
    InvalidConfig = 0,
    /// A count exceeds a capacity.
    CapacityExceeded = 1,
    /// A TickInput arrived before any valid Config.
    NotConfigured = 2,
    /// A sequence number not newer than the last one accepted.
    StaleSequence = 3,
    /// A Config chunk out of order, duplicate, of the wrong length, or a whole-Config CRC
    /// mismatch.
    BadChunk = 4,
    /// The peer speaks another protocol version.
    UnsupportedVersion = 5,
    /// A valid message that makes no sense now (e.g. a TickOutput sent to the planner).
    UnexpectedMessage = 6,
    /// A TickInput inconsistent with the Config (e.g. robot count, target index).
    InvalidInput = 7,
}

/// Either way: a request was refused. The header's sequence number is the refused frame's.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Nack {
    /// What kind of refusal.
    pub code: NackCode,
    /// The field and the reason, e.g. `"sensing_zones[1].cov: not positive definite"`.
    pub detail: String<NACK_DETAIL_LEN>,
}

impl Nack {
    /// A Nack whose detail is `detail`, cut at a character boundary to fit.
    pub fn new(code: NackCode, detail: &str) -> Nack {
        let mut s = String::new();
        for c in detail.chars() {
            if s.push(c).is_err() {
                break;
            }
        }
        Nack { code, detail: s }
    }

    /// A Nack whose detail is `detail`'s text ([`crate::describe`]), cut to fit.
    pub fn describing(code: NackCode, detail: &(impl crate::describe::Describe + ?Sized)) -> Nack {
        let mut t = crate::describe::Text::<NACK_DETAIL_LEN>::new();
        detail.describe(&mut t);
        Nack {
            code,
            detail: t.into_string(),
        }
    }

    /// A Nack whose detail is `detail`'s code ([`crate::describe::Coded`]), which the
    /// receiver turns back into the text.
    pub fn coded<E: crate::describe::Coded>(code: NackCode, detail: &E) -> Nack {
        Nack::with_code(code, E::KIND, detail.code())
    }

    /// [`Nack::coded`]'s work, one copy for every coded type.
    #[inline(never)]
    fn with_code(code: NackCode, kind: &str, numbers: [u32; 3]) -> Nack {
        let mut t = crate::describe::Text::<NACK_DETAIL_LEN>::new();
        crate::describe::write_code(kind, numbers, &mut t);
        Nack {
            code,
            detail: t.into_string(),
        }
    }
}

impl core::fmt::Display for NackCode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let s = match self {
            NackCode::InvalidConfig => "invalid config",
            NackCode::CapacityExceeded => "capacity exceeded",
            NackCode::NotConfigured => "not configured",
            NackCode::StaleSequence => "stale sequence number",
            NackCode::BadChunk => "bad config chunk",
            NackCode::UnsupportedVersion => "unsupported protocol version",
            NackCode::UnexpectedMessage => "unexpected message",
            NackCode::InvalidInput => "invalid tick input",
        };
        f.write_str(s)
    }
}

#[cfg(test)]
#[allow(
    clippy::cast_possible_truncation,
    reason = "test data: indices below the capacities"
)]
mod tests {
    use super::*;

    fn input() -> TickInput {
        let mut t = TickInput {
            time_ms: 1234,
            ..Default::default()
        };
        for i in 0..3 {
            t.robots
                .push(RobotInput {
                    pos_cm: [i * 100, -i * 50],
                    vel_mm_s: [i as i16 * 300, -250],
                    sensor_ok: i != 1,
                    link_ok: true,
                })
                .unwrap();
        }
        t
    }

    fn meas(robot: u8, target: u8) -> Measurement {
        Measurement {
            robot,
            target,
            range_cm: 100 * u16::from(robot) + u16::from(target),
            bearing: Bearing(0x1234),
        }
    }

    #[test]
    fn tick_input_measurements_come_back_sorted_whatever_the_order_sent() {
        let mut t = input();
        for (r, g) in [(2, 1), (0, 3), (2, 0), (0, 0)] {
            t.measurements.push(meas(r, g)).unwrap();
        }
        let mut buf = [0u8; TickInput::POSTCARD_MAX_SIZE];
        let bytes = postcard::to_slice(&t, &mut buf).unwrap();
        let back: TickInput = postcard::from_bytes(bytes).unwrap();
        t.sort_measurements();
        assert_eq!(back, t);
    }

    #[test]
    fn tick_input_rejects_inconsistent_measurements() {
        let mut buf = [0u8; TickInput::POSTCARD_MAX_SIZE];
        let mut t = input();
        t.measurements.push(meas(3, 0)).unwrap();
        assert_eq!(
            t.target_masks(),
            Err(TickInputError::RobotOutOfRange { measurement: 0 })
        );
        assert!(postcard::to_slice(&t, &mut buf).is_err());

        let mut t = input();
        t.measurements.push(meas(0, MAX_TARGETS as u8)).unwrap();
        assert_eq!(
            t.target_masks(),
            Err(TickInputError::TargetOutOfRange { measurement: 0 })
        );

        let mut t = input();
        t.measurements.push(meas(1, 2)).unwrap();
        t.measurements.push(meas(1, 2)).unwrap();
        assert_eq!(
            t.target_masks(),
            Err(TickInputError::Duplicate { measurement: 1 })
        );
    }

    #[test]
    fn tick_input_decoder_rejects_reserved_bits_and_robot_overflow() {
        // time 0, one robot at (0,0) at rest, word with bit 10 set.
        let bad_word = [0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x80, 0x08];
        assert!(postcard::from_bytes::<TickInput>(&bad_word).is_err());
        let too_many = [0x00, (MAX_ROBOTS + 1) as u8];
        assert!(postcard::from_bytes::<TickInput>(&too_many).is_err());
        let ok = [0x00, 0x01, 0x00, 0x00, 0x01, 0x02, 0x03];
        let t = postcard::from_bytes::<TickInput>(&ok).unwrap();
        assert_eq!(
            t.robots[0],
            RobotInput {
                pos_cm: [0, 0],
                vel_mm_s: [-1, 1],
                sensor_ok: true,
                link_ok: true
            }
        );
    }

    #[test]
    fn nack_detail_is_cut_to_capacity_at_a_char_boundary() {
        let long = "é".repeat(40); // 80 bytes
        let n = Nack::new(NackCode::InvalidConfig, &long);
        assert_eq!(n.detail.len(), 64);
        assert!(n.detail.chars().all(|c| c == 'é'));
    }

    #[test]
    fn kind_codes_round_trip_and_unknown_codes_are_none() {
        for k in Kind::ALL {
            assert_eq!(Kind::from_code(k.code()), Some(k));
        }
        assert_eq!(Kind::from_code(9), None);
        assert_eq!(Kind::from_code(15), None);
    }
}
