//! Length prefixes decoded as u32 varints on every platform (SPEC §5).
//!
//! postcard writes a `heapless::Vec`'s length as a `usize` varint and reads it back with the
//! platform's width: up to 10 bytes on a 64-bit host, 5 on the 32-bit MCU. A length carried in
//! 6 to 10 bytes (zero-padded, non-canonical) was therefore accepted by the host's planner and
//! refused by the firmware: the same bytes, two verdicts. With `#[serde(with = "wire_len")]`
//! a length is written and read as a `u32` varint (≤ 5 bytes) on both ends. The bytes of a
//! canonical encoding are unchanged: a length below 2³² has the same varint as `usize` or
//! `u32`. Human-readable formats (JSON) keep serde's plain sequence.

use core::marker::PhantomData;

use heapless::Vec;
use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Writes `v` as its length (u32 varint) and its elements.
pub fn serialize<S: Serializer, T: Serialize, const N: usize>(
    v: &Vec<T, N>,
    s: S,
) -> Result<S::Ok, S::Error> {
    if s.is_human_readable() {
        return v.serialize(s);
    }
    let len = u32::try_from(v.len()).map_err(|_| serde::ser::Error::custom("length"))?;
    let mut t = s.serialize_tuple(v.len() + 1)?;
    t.serialize_element(&len)?;
    for x in v {
        t.serialize_element(x)?;
    }
    t.end()
}

/// Reads a length (u32 varint, at most `N`) and that many elements.
pub fn deserialize<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
    d: D,
) -> Result<Vec<T, N>, D::Error> {
    if d.is_human_readable() {
        return Vec::deserialize(d);
    }
    struct Elements<T, const N: usize>(PhantomData<T>);
    impl<'de, T: Deserialize<'de>, const N: usize> Visitor<'de> for Elements<T, N> {
        type Value = Vec<T, N>;
        fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            f.write_str("a u32 length and at most N elements")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let len: u32 = seq
                .next_element()?
                .ok_or_else(|| de::Error::invalid_length(0, &self))?;
            let len = usize::try_from(len).map_err(|_| de::Error::invalid_length(N + 1, &self))?;
            if len > N {
                return Err(de::Error::invalid_length(len, &self));
            }
            let mut v = Vec::new();
            for i in 0..len {
                let x = seq
                    .next_element()?
                    .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                // len ≤ N: the push cannot fail.
                v.push(x).map_err(|_| de::Error::invalid_length(i, &self))?;
            }
            Ok(v)
        }
    }
    d.deserialize_tuple(N + 1, Elements::<T, N>(PhantomData))
}
