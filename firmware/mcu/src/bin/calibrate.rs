//! What one cost-clock count is: times loops of known instruction counts with the board's
//! [`planner::serve::CostClock`] and logs the counts, then exits (under QEMU, with status 0).
//! `firmware/qemu/tests` runs it to pin the meaning of `Telemetry.cost`.
#![no_std]
#![no_main]

use core::arch::asm;

use cortex_m_rt::entry;
use firmware::board::Board;
use firmware::info;
use planner::serve::CostClock as _;

/// Prefix of each result line: `calibrate: N instructions -> C counts`.
const PREFIX: &str = "calibrate:";

#[entry]
fn main() -> ! {
    let Board { mut clock, .. } = Board::init();
    // The last loop is longer than one SysTick period (2^24 counts): the count must include
    // the wraps.
    for loops in [1_000u32, 100_000, 1_000_000, 400_000_000] {
        clock.start();
        // Two instructions per iteration (subs, bne).
        // SAFETY: register-only arithmetic and a local branch.
        unsafe {
            asm!(
                "2:",
                "subs {n}, {n}, #1",
                "bne 2b",
                n = inout(reg) loops => _,
                options(nomem, nostack),
            );
        }
        let counts = clock.elapsed();
        info!(
            PREFIX,
            " ",
            2 * loops,
            " instructions -> ",
            counts,
            " counts"
        );
    }
    firmware::board::done()
}
