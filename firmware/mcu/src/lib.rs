//! The vigil planner as a Cortex-M4F program.
//!
//! The binary (`src/bin/firmware.rs`) is board init plus [`planner::serve::run`] with `f32`:
//! the tick loop, the Config transfer and every answer are the planner crate's, shared with
//! the host's SIL build. This crate holds only what differs per board:
//!
//! - [`board`]: one module per board, selected by feature — a UART implementing
//!   `embedded_io::{Read, Write}`, a [`planner::serve::CostClock`], logging, exit.
//! - [`key`]: the team key, read from the board's key record (not from the image).
//! - [`stack`]: stack painting at boot and the high-water mark.
//! - [`Watched`]: the UART wrapped so that the high-water mark is checked after every reply.
//! - [`TICK_BUDGET_CYCLES`]: the per-tick cost budget the QEMU test holds the image to.
//!
//! Features (exactly one; `build.rs` refuses none or both): `qemu` (default, QEMU
//! `mps2-an386`) and `nucleo-f446re` (STM32F446RE).
#![no_std]

#[cfg(all(feature = "qemu", feature = "nucleo-f446re"))]
compile_error!("features `qemu` and `nucleo-f446re` are exclusive: pick one board");
#[cfg(not(any(feature = "qemu", feature = "nucleo-f446re")))]
compile_error!("enable a board feature: `qemu` (default) or `nucleo-f446re`");

pub mod board;
pub mod key;
pub mod log;
pub mod stack;

/// Logs a line made of the pieces given, in order and without separators: `&str`s, integers
/// (`u8`, `u32`) and [`log::Hex`]: `info!("used ", n, " bytes")`. Semihosting (QEMU's stdout)
/// under `qemu`, defmt over RTT on a board. The line is built with
/// [`protocol::describe`], not `core::fmt`, which would cost the image about 3 KB of flash.
#[macro_export]
macro_rules! info {
    ($($piece:expr),+ $(,)?) => {{
        let mut line = $crate::log::Line::new();
        $( $crate::log::put(&mut line, &$piece); )+
        line.emit();
    }};
}

/// What a second call of something called once does (`main`'s statics, `Board::init`'s
/// peripherals): panic, which prints the caller's location. Not `expect`, whose message goes
/// through `<&str as Display>` (640 bytes of `core::fmt` in the image).
#[cold]
#[track_caller]
pub fn twice() -> ! {
    panic!("called twice")
}

/// Per-tick cost budget in [`board::CostClock`] counts (SysTick under QEMU: one count is 40
/// instructions, see `src/bin/calibrate.rs`), for the 4-robot, 2-target, 1-sensing-zone,
/// 1-comm-zone closed loop of `firmware/qemu/tests/qemu_session.rs`: set at its measured
/// maximum (14 005 counts, ≈ 560 000 instructions; p50 7 634) plus about 30 %, as 18 500; the
/// maximum grew with the features since to 18 410 counts (main 8cfc195), the flash cuts of
/// docs/PERFORMANCE.md "The zone belief (issue #13): what it costs on the MCU" take it to
/// 18 524 (their out-of-line calls, +0.6 %) and the zone belief in the image to about 18 600
/// (18 604 on 0e5ae10; 18 883 as shipped with it, main 6e42eeb): 19 000 kept 0.6 % of room. The constraint screening in the image
/// (docs/PERFORMANCE.md, "Safe constraint screening in the image") takes this mission's
/// maximum from 18 870 to 19 049 counts, the same ticks and iterations: the mission plans under
/// the paper's limits, where nothing is screened, and what it pays is the passes' tests of the
/// screen (a flag per constraint, 1 %), not the screening; fig3's flyable ticks, where it
/// drops most constraints, are 30 % cheaper at the median. 19 500 kept 2.4 % of room. The f32
/// floor rules under the paper's limits too (`planner::solver::Settings::floor_rules`;
/// docs/PERFORMANCE.md, "The start of a tick, and the floor rules under every formulation") end this mission's
/// tick 27 at the floor after 9 iterations instead of 17, and the closed loop goes another
/// way from there: 412 iterations in 60 ticks instead of 446, p50 7 145 counts instead of
/// 7 937, and its longest tick is now tick 28, 21 iterations and 21 869 counts (before: 17
/// iterations, 19 049); with the passes' table of next positions, 7 065 and 21 581. 23 000
/// keeps 6 % of room. The test fails if a tick goes over it. The aim, 150 000 instructions (3 750 counts)
/// per tick, is not met: docs/PERFORMANCE.md, "Firmware under QEMU", has the gap and where
/// the instructions go.
pub const TICK_BUDGET_CYCLES: u32 = 23_000;

/// The footprint the planner must have on a small Cortex-M4F: flash (.vector_table + .text
/// + .rodata + .data) …
pub const FLASH_TARGET_BYTES: u32 = 64 * 1024;
/// … and RAM (.data + .bss + .uninit + peak stack).
pub const RAM_TARGET_BYTES: u32 = 32 * 1024;

/// What the QEMU image may not grow past (the test enforces it): the targets themselves. Flash
/// 64 416 bytes and RAM 27 932 bytes (16 544 static + 11 388 stack, the ticks' peak), measured
/// 2026-12-15 with the robot limits of issue #12 and 4 + 4 zones of capacity: 1.1 KB of flash
/// to the 64 KiB target, which the checkout path also eats into (panic locations carry it,
/// about 10 bytes of flash per character of the repository's path), and 4.7 KB of RAM.
/// docs/PERFORMANCE.md, "Firmware under QEMU", lists the contributors. Both fit the
/// NUCLEO-F446RE (512 KiB flash, 128 KiB RAM) with room.
pub const FLASH_CEILING_BYTES: u32 = 64 * 1024;
/// See [`FLASH_CEILING_BYTES`].
pub const RAM_CEILING_BYTES: u32 = 32 * 1024;

/// The watchdog's timeout (ms): the longest a request may be served without the watchdog
/// being fed (waiting for the host feeds it). Two periods of the longest tick a Config may
/// ask for (`planner::model::bounds::DT_S`, 1 s), whose solve the work budget keeps within
/// half its period (`planner::solver::SOLVE_SHARE`) on the reference board; at the default
/// 0.1 s it is 20 periods. The board resets when it runs out (`board`): CMSDK watchdog under
/// QEMU, IWDG on the NUCLEO-F446RE.
pub const WATCHDOG_TIMEOUT_MS: u32 = 2_000;

/// The line the firmware prints when the watchdog fires, before the reset (QEMU).
pub const WATCHDOG_REPORT: &str = "watchdog: a request ran past its timeout; resetting";

/// Start of the line printed after every reply: `stack: reply N used B`, the bytes of stack
/// used (high-water mark) while serving the request that reply answered. The QEMU test parses it.
pub const STACK_REPORT_PREFIX: &str = "stack: reply";

/// A byte stream that measures the stack used per request: after every flush (every reply has
/// left, the request's frames are popped) it reports the high-water mark over [`info!`] and
/// paints the free stack again. Never inside a tick, so none of it counts in a tick's cost.
pub struct Watched<U> {
    inner: U,
    replies: u32,
}

impl<U> Watched<U> {
    /// Watches `inner`, with no reply sent yet.
    pub fn new(inner: U) -> Self {
        Self { inner, replies: 0 }
    }
}

impl<U: embedded_io::ErrorType> embedded_io::ErrorType for Watched<U> {
    type Error = U::Error;
}

impl<U: embedded_io::Read> embedded_io::Read for Watched<U> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        self.inner.read(buf)
    }
}

impl<U: embedded_io::Write> embedded_io::Write for Watched<U> {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.inner.write(buf)
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        self.inner.flush()?;
        let used = stack::high_water();
        info!(
            STACK_REPORT_PREFIX,
            " ",
            self.replies,
            " used ",
            u32::try_from(used).unwrap_or(u32::MAX)
        );
        self.replies = self.replies.wrapping_add(1);
        stack::paint();
        Ok(())
    }
}
