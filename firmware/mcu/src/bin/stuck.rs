//! A test program, not the firmware: the firmware's tick loop whose third tick after every
//! boot never ends, so that the watchdog must reset the board (firmware/qemu/tests/
//! qemu_watchdog.rs). The hang is in this program's own cost clock (`clock.start()` is the
//! first thing a tick does), so the firmware image has no code path to it: no input can hang
//! the shipped firmware, and the test still exercises the firmware's own board glue, watchdog
//! and serve loop. Built next to the firmware by `cargo build --release`, like `calibrate`.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use firmware::board::{self, Board};
use firmware::{info, stack, Watched};
use planner::serve::{run, CostClock, Server};
use protocol::{Key, LinkAuth, Role, Transport};

/// The tick (counted from 1 after boot) that hangs.
const STUCK_TICK: u32 = 3;

/// The board's clock, hanging at the start of tick [`STUCK_TICK`].
struct StuckClock {
    inner: board::CostClock,
    ticks: u32,
}

impl CostClock for StuckClock {
    fn start(&mut self) {
        self.ticks += 1;
        if self.ticks == STUCK_TICK {
            info!("stuck: tick ", self.ticks, " hangs");
            // A busy loop (not `spin_loop`, whose YIELD makes QEMU leave the translated code at
            // every turn): the watchdog's time is the instruction count under `-icount`.
            loop {
                core::sync::atomic::compiler_fence(core::sync::atomic::Ordering::SeqCst);
            }
        }
        self.inner.start();
    }

    fn elapsed(&mut self) -> u32 {
        self.inner.elapsed()
    }
}

#[entry]
fn main() -> ! {
    stack::paint();
    let Board { uart, clock } = Board::init();
    let server: &'static mut Server<f32> =
        cortex_m::singleton!(: Server<f32> = Server::new()).unwrap_or_else(|| firmware::twice());
    // Booted without a key record: the insecure all-zero key, as the firmware would serve.
    let mut link = Transport::new(
        Watched::new(uart),
        LinkAuth::new(Role::Planner, &Key::INSECURE),
    );
    info!("stuck: serving; tick ", STUCK_TICK, " will hang");
    let mut clock = StuckClock {
        inner: clock,
        ticks: 0,
    };
    let _ = run(&mut link, server, &mut clock);
    board::fail()
}
