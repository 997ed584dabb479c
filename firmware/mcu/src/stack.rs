//! Stack painting: the free RAM between the end of the static data and the initial stack
//! pointer is filled with a pattern at boot; the deepest word no longer holding it is the
//! stack's high-water mark. (The stack grows down from `_stack_start`, the end of RAM, toward
//! `__sheap`, the end of `.bss`/`.uninit`; no heap is linked, so that whole span is stack.)
//!
//! The figure is exact to a word unless a frame happened to store the pattern itself at its
//! deepest word, which would under-report by that word.
#![allow(unsafe_code)]

use core::ptr::{addr_of, read_volatile, write_volatile};

/// The paint. Not a value the planner stores (not a small integer, not a plausible f32:
/// it is a NaN payload), so a used word is unlikely to keep it.
pub const PAINT: u32 = 0x7FC5_A5A5;

extern "C" {
    /// End of the static data (cortex-m-rt's link.x); the lowest address the stack can reach.
    static __sheap: u32;
    /// Initial stack pointer, the end of RAM (cortex-m-rt's link.x).
    static _stack_start: u32;
}

fn bottom() -> usize {
    addr_of!(__sheap) as usize
}

fn top() -> usize {
    addr_of!(_stack_start) as usize
}

/// Bytes between the end of the static data and the end of RAM.
pub fn size() -> usize {
    top() - bottom()
}

/// Paints from the end of the static data up to just below the current stack pointer: first
/// thing in `main`, and again whenever a measurement is done, to start the next one. Words
/// pushed below the stack pointer by an exception while painting are simply painted over, so
/// the next measurement misses at most that exception's frame.
#[inline(never)]
pub fn paint() {
    let sp = cortex_m::register::msp::read() as usize;
    // Leave the words just below the stack pointer alone: this function may spill there.
    let end = sp.saturating_sub(64) & !3;
    let mut p = bottom();
    while p < end {
        // SAFETY: [bottom, end) is RAM owned by nothing yet: below every live stack frame and
        // above every static.
        unsafe { write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
}

/// Bytes of stack used so far at most: from the end of RAM down to the deepest word that lost
/// its paint.
pub fn high_water() -> usize {
    let mut p = bottom();
    let top = top();
    // SAFETY: [bottom, top) is RAM; words are read, never written.
    while p < top && unsafe { read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    top - p
}
