//! Fixed-point conversions shared by both ends of the line.
//!
//! The wire carries integers where a float would cost too many bytes (see `SPEC.md`, "Units and
//! quantisation"). Both ends must quantise the same way, so the conversions live here.
//!
//! Panic contract: every function here is total. NaN maps to 0 and out-of-range values
//! saturate, because Rust's float-to-integer `as` casts saturate and send NaN to 0.

use core::f32::consts::PI;

/// Centimetres per metre: positions and ranges travel in whole centimetres.
pub const CM_PER_M: f32 = 100.0;
/// Millimetres per second per metre per second: commands travel in whole mm/s.
pub const MM_S_PER_M_S: f64 = 1000.0;
/// Bearing quantum, in radians: 2π / 65536.
pub const BEARING_QUANTUM_RAD: f32 = 2.0 * PI / 65536.0;

/// Metres to centimetres, rounded to nearest (half away from zero), saturating at the i32 range.
#[allow(
    clippy::cast_possible_truncation,
    reason = "the saturating float-to-int cast is the documented rounding"
)]
pub fn cm_from_m(m: f32) -> i32 {
    libm::roundf(m * CM_PER_M) as i32
}

/// Centimetres to metres.
pub fn m_from_cm(cm: i32) -> f32 {
    cm as f32 / CM_PER_M
}

/// A non-negative range in metres to centimetres, rounded to nearest, saturating to
/// `0..=u16::MAX` (655.35 m).
#[allow(
    clippy::cast_possible_truncation,
    reason = "the saturating float-to-int cast is the documented rounding"
)]
pub fn range_cm_from_m(m: f32) -> u16 {
    libm::roundf(m * CM_PER_M) as u16
}

/// Range in centimetres to metres.
pub fn m_from_range_cm(cm: u16) -> f32 {
    f32::from(cm) / CM_PER_M
}

/// A velocity component in m/s to mm/s, rounded toward zero and saturating at the i16 range
/// (NaN is 0).
///
/// Rounding toward zero means `|mps_from_mm_s(mm_s_from_mps(v))| <= |v|`: a quantised command
/// never exceeds the bound the planner enforced on the float. The product v·1000 is formed
/// exactly, in integers (v = ±m·2^e with m < 2²⁴, so m·1000 < 2³⁴), so no rounding of it can
/// push it up; this is the value `(f64::from(v) * 1000.0) as i16` gives (an f32 times 1000 is
/// exact in f64), without f64 arithmetic, which is software on the Cortex-M4F.
#[allow(
    clippy::cast_possible_truncation,
    reason = "1000.0 as u64 is exact; both magnitudes are clamped to the i16 range first"
)]
pub fn mm_s_from_mps(v: f32) -> i16 {
    let bits = v.to_bits();
    let negative = bits >> 31 != 0;
    let biased = (bits >> 23) & 0xFF;
    let fraction = bits & 0x7F_FFFF;
    let magnitude: u64 = if biased == 0xFF {
        if fraction != 0 {
            return 0; // NaN
        }
        u64::MAX // ±∞
    } else {
        // |v| = m · 2^(e − 150), subnormals with e = 1 and no implicit bit.
        let (m, e) = if biased == 0 {
            (fraction, 1)
        } else {
            (fraction | 0x80_0000, biased)
        };
        let product = u64::from(m) * MM_S_PER_M_S as u64;
        if e >= 150 {
            // |v| ≥ 2²³ m/s: saturated whatever the shift.
            product << (e - 150).min(20)
        } else {
            product.checked_shr(150 - e).unwrap_or(0)
        }
    };
    if negative {
        // −32 768 ..= 0
        -(magnitude.min(32_768) as i32) as i16
    } else {
        magnitude.min(i16::MAX as u64) as i16
    }
}

/// A velocity component in mm/s to m/s, correctly rounded, hence monotone: see
/// [`mm_s_from_mps`]. (One f32 division of two exact operands: the same value as rounding the
/// f64 quotient, which would be software on the Cortex-M4F.)
#[allow(clippy::cast_possible_truncation, reason = "1000.0 is exact in f32")]
pub fn mps_from_mm_s(v: i16) -> f32 {
    f32::from(v) / MM_S_PER_M_S as f32
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(rad: f32) -> f32 {
    if !rad.is_finite() {
        return 0.0;
    }
    // remainder(x, 2π) lies in [−π, π]; map −π to π.
    let r = libm::remainderf(rad, 2.0 * PI);
    if r <= -PI {
        r + 2.0 * PI
    } else if r > PI {
        r - 2.0 * PI
    } else {
        r
    }
}

/// A bearing quantised to 2π/65536 rad, sent as two fixed little-endian bytes.
///
/// The raw value is read as a two's-complement i16 `k`, meaning `k · 2π/65536` rad; `k = −32768`
/// means π, so decoded bearings lie in (−π, π].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Bearing(pub u16);

impl Bearing {
    /// Quantises an angle in radians (any value; it is wrapped first), to nearest.
    #[allow(
        clippy::cast_possible_truncation,
        reason = "k ∈ [−32768, 32768]; as u16 wraps it to the two's-complement raw value on purpose \
                  (32768 and −32768 both to 0x8000)"
    )]
    pub fn from_rad(rad: f32) -> Self {
        let turns = wrap_angle(rad) / (2.0 * PI); // in (−0.5, 0.5]
        let k = libm::roundf(turns * 65536.0) as i32; // in [−32768, 32768]
                                                      // 32768 (π) and −32768 (−π) are the same angle: both map to raw 0x8000.
        Bearing(k as u16)
    }

    /// The angle in radians, in (−π, π].
    pub fn to_rad(self) -> f32 {
        let k = self.0 as i16;
        if k == i16::MIN {
            PI
        } else {
            f32::from(k) * BEARING_QUANTUM_RAD
        }
    }
}

impl serde::Serialize for Bearing {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // Fixed width: a uniformly distributed angle would take 3 bytes as a varint half the time.
        self.0.to_le_bytes().serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for Bearing {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        <[u8; 2]>::deserialize(d).map(|b| Bearing(u16::from_le_bytes(b)))
    }
}

impl postcard::experimental::max_size::MaxSize for Bearing {
    const POSTCARD_MAX_SIZE: usize = 2;
}

#[cfg(test)]
#[allow(
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    reason = "the conversions are exact by design and are checked against their f64 forms bit for bit"
)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_lands_in_half_open_interval() {
        for i in -2000..=2000 {
            let a = i as f32 * 0.01;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            assert!(libm::fabsf(libm::sinf(w) - libm::sinf(a)) < 1e-3);
        }
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(f32::NAN), 0.0);
    }

    #[test]
    fn bearing_quantisation_error_is_at_most_half_a_quantum() {
        for i in -3141..=3141 {
            let a = i as f32 * 0.001;
            let back = Bearing::from_rad(a).to_rad();
            assert!(
                libm::fabsf(back - a) <= 0.5 * BEARING_QUANTUM_RAD + 1e-6,
                "{a} -> {back}"
            );
        }
    }

    #[test]
    fn bearing_pi_and_minus_pi_decode_to_pi() {
        assert_eq!(Bearing::from_rad(PI).0, 0x8000);
        assert_eq!(Bearing::from_rad(-PI).0, 0x8000);
        assert_eq!(Bearing(0x8000).to_rad(), PI);
        assert_eq!(Bearing::from_rad(0.0).0, 0);
    }

    /// The integer forms give what the f64 forms they replace gave.
    #[test]
    fn command_conversions_equal_their_f64_forms() {
        let by_f64 = |v: f32| (f64::from(v) * MM_S_PER_M_S) as i16;
        // Every bit pattern with a stride (all signs, exponents, NaNs, subnormals) …
        let mut bits = 0u32;
        loop {
            let v = f32::from_bits(bits);
            assert_eq!(mm_s_from_mps(v), by_f64(v), "{v:e} ({bits:#x})");
            match bits.checked_add(4_999) {
                Some(b) => bits = b,
                None => break,
            }
        }
        // … and both sides of every mm/s boundary in range.
        for k in -40_000..=40_000 {
            let v = k as f32 / 1000.0;
            for w in [v, v.next_up(), v.next_down()] {
                assert_eq!(mm_s_from_mps(w), by_f64(w), "{w:e}");
            }
        }
        for v in [
            0.0,
            -0.0,
            f32::MIN_POSITIVE,
            f32::MAX,
            f32::MIN,
            32.767,
            -32.768,
        ] {
            assert_eq!(mm_s_from_mps(v), by_f64(v), "{v:e}");
        }
        for v in i16::MIN..=i16::MAX {
            assert_eq!(
                mps_from_mm_s(v),
                (f64::from(v) / MM_S_PER_M_S) as f32,
                "{v}"
            );
        }
    }

    #[test]
    fn command_quantisation_rounds_toward_zero() {
        assert_eq!(mm_s_from_mps(1.9999), 1999);
        assert_eq!(mm_s_from_mps(-1.9999), -1999);
        assert_eq!(mm_s_from_mps(0.1), 100);
        assert_eq!(mm_s_from_mps(f32::NAN), 0);
        assert_eq!(mm_s_from_mps(1e9), i16::MAX);
        assert_eq!(mm_s_from_mps(-1e9), i16::MIN);
    }

    #[test]
    fn centimetre_conversions_round_to_nearest_and_saturate() {
        assert_eq!(cm_from_m(1.234), 123);
        assert_eq!(cm_from_m(-1.236), -124);
        assert_eq!(cm_from_m(f32::INFINITY), i32::MAX);
        assert_eq!(range_cm_from_m(-3.0), 0);
        assert_eq!(range_cm_from_m(1e6), u16::MAX);
        assert_eq!(m_from_cm(250), 2.5);
        assert_eq!(m_from_range_cm(150), 1.5);
    }
}
