//! Compile-time capacities. Counts are runtime values checked against these by validation.
//!
//! They size every buffer in the crate, so the planner's memory is fixed at build time:
//! the largest objects are the solver's multipliers, one per constraint ([`MAX_CONSTRAINTS`]),
//! and its two Newton matrices, symmetric and packed: `(2M + 1)(2M + 2)/2` scalars each for
//! M = [`MAX_ROBOTS`] (see [`crate::linalg`]).
//!
//! The mission's capacities are the wire protocol's, defined once in [`protocol`]: a Config or
//! a TickInput that the wire can carry always fits the planner, and nothing is truncated.

/// Robots in the team.
pub const MAX_ROBOTS: usize = protocol::MAX_ROBOTS;
/// Targets tracked.
pub const MAX_TARGETS: usize = protocol::MAX_TARGETS;
/// Sensing danger zones.
pub const MAX_SENSING_ZONES: usize = protocol::MAX_SENSING_ZONES;
/// Communication danger zones.
pub const MAX_COMM_ZONES: usize = protocol::MAX_COMM_ZONES;
/// Measurements in one tick: every robot may measure every target once.
pub const MAX_MEASUREMENTS: usize = protocol::MAX_MEASUREMENTS;

// The planner's masks are u32 bit sets over robots (sensing, neighbours).
const _: () = assert!(MAX_ROBOTS <= 32);
// Robot, target, zone and variable indices travel as `u8` (constraint ids, error fields, the
// solver's free-variable list): see [`index_u8`].
const _: () = assert!(MAX_ROBOTS <= u8::MAX as usize);
const _: () = assert!(MAX_TARGETS <= u8::MAX as usize);
const _: () = assert!(MAX_SENSING_ZONES <= u8::MAX as usize);
const _: () = assert!(MAX_COMM_ZONES <= u8::MAX as usize);
const _: () = assert!(MAX_VARS_PHASE1 <= u8::MAX as usize);

/// A robot, target, zone or decision-variable index as the `u8` that constraint ids, error
/// fields and the solver carry. The caller's index is below one of this module's capacities (it
/// counts the entries of a buffer sized by one, or of a validated Config), and every capacity
/// is at most `u8::MAX` (asserted at compile time above), so the cast is exact.
#[inline(always)]
#[allow(
    clippy::cast_possible_truncation,
    reason = "i < a capacity of this module ≤ u8::MAX (const-asserted above)"
)]
pub(crate) fn index_u8(i: usize) -> u8 {
    debug_assert!(i <= u8::MAX as usize);
    i as u8
}
const _: () = assert!(MAX_CONSTRAINTS <= u16::MAX as usize);

/// A constraint's index in the order as a `u16`: below [`MAX_CONSTRAINTS`], which is at most
/// `u16::MAX` (asserted at compile time above), so the cast is exact.
#[inline(always)]
#[allow(
    clippy::cast_possible_truncation,
    reason = "k < MAX_CONSTRAINTS ≤ u16::MAX (const-asserted above)"
)]
pub(crate) fn index_u16(k: usize) -> u16 {
    debug_assert!(k <= u16::MAX as usize);
    k as u16
}
/// The items in a `heapless::Vec` of capacity `N`, those past `N` dropped. For a source that
/// holds at most `N` (one of this module's capacities, shared with its destination), the same
/// as `collect()`, which panics on overflow (an `expect` whose message keeps `core::fmt`'s
/// string formatting, 640 bytes, in the MCU image).
pub fn gather<T, const N: usize>(items: impl IntoIterator<Item = T>) -> heapless::Vec<T, N> {
    let mut v = heapless::Vec::new();
    for x in items {
        let _ = v.push(x);
    }
    v
}
/// Decision variables: a 2-D command per robot.
pub const MAX_VARS: usize = 2 * MAX_ROBOTS;
/// Decision variables plus the phase-1 slack.
pub const MAX_VARS_PHASE1: usize = MAX_VARS + 1;
/// Constraints at full capacity: robot × sensing zone (eq. 11), robot × target (the standoff),
/// two per robot (the norm speed and acceleration bounds), robot × neighbour × communication
/// zone (eq. 13), robot pairs (separation). The solver keeps one multiplier each.
pub const MAX_CONSTRAINTS: usize = MAX_ROBOTS * MAX_SENSING_ZONES
    + MAX_ROBOTS * MAX_TARGETS
    + 2 * MAX_ROBOTS
    + MAX_ROBOTS * (MAX_ROBOTS - 1) * MAX_COMM_ZONES
    + MAX_ROBOTS * (MAX_ROBOTS - 1) / 2;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gather_is_collect_within_the_capacity_and_drops_past_it() {
        let v: heapless::Vec<u32, 4> = gather(0..3);
        assert_eq!(v, (0..3).collect::<heapless::Vec<u32, 4>>());
        let cut: heapless::Vec<u32, 4> = gather(0..9);
        assert_eq!(cut.as_slice(), &[0, 1, 2, 3]);
    }
}
