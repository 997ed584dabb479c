//! QEMU `-M mps2-an386`: an ARM MPS2 FPGA image with a Cortex-M4 (FPU), core clock 25 MHz.
//!
//! - UART0, a CMSDK APB UART at `0x4000_4000`, is the line (`-serial pty`). Polled: `read`
//!   spins until a byte is there, then takes whatever else is waiting.
//! - SysTick on the core clock is the cost clock. Under `-icount shift=0` QEMU retires one
//!   instruction per nanosecond of virtual time and SysTick counts at 25 MHz of that time, so
//!   one count is 40 emulated instructions, identical from run to run.
//! - Semihosting carries logging, panics and the exit status.
//! - The watchdog is the CMSDK APB watchdog at `0x4000_8000`, clocked (`WDOGCLK`) by the
//!   25 MHz system clock. QEMU 7.2 models it (hw/watchdog/cmsdk-apb-watchdog.c, wired in
//!   hw/arm/mps2.c): its counter reloads from WDOGLOAD on a write of WDOGINTCLR (the feed);
//!   at zero it raises its interrupt, which mps2.c wires to the core's NMI, and reloads; at
//!   zero again with the interrupt still raised and RESEN set, it resets the machine
//!   (`watchdog_perform_action`, QEMU's default action `reset`). The NMI handler here resets
//!   at the first expiry already (SYSRESETREQ), after a log line; RESEN is the fallback. A
//!   reset reloads the ELF and boots the firmware anew: the UART's pty and QEMU's stdout stay
//!   as they were, so the host sees the boot banner again and its next Hello is answered.
#![allow(unsafe_code)]

use core::convert::Infallible;
use core::ptr::{read_volatile, write_volatile};
use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::{SCB, SYST};
use cortex_m_rt::{exception, ExceptionFrame};
use cortex_m_semihosting::debug;
use protocol::describe::Sink as _;

/// The board's name in logs.
pub const NAME: &str = "mps2-an386 (QEMU)";
/// Core clock of the MPS2 FPGA images, Hz.
pub const CORE_HZ: u32 = 25_000_000;
/// Line rate written to BAUDDIV. QEMU moves the bytes as fast as the pty takes them anyway.
pub const BAUD: u32 = 115_200;

const UART0: usize = 0x4000_4000;
const DATA: usize = 0x0;
const STATE: usize = 0x4;
const CTRL: usize = 0x8;
const BAUDDIV: usize = 0x10;
const WDOG: usize = 0x4000_8000;
const WDOG_LOAD: usize = 0x0;
const WDOG_CONTROL: usize = 0x8;
const WDOG_INTCLR: usize = 0xC;
const WDOG_INTEN: u32 = 1 << 0;
const WDOG_RESEN: u32 = 1 << 1;
const STATE_TX_FULL: u32 = 1 << 0;
const STATE_RX_FULL: u32 = 1 << 1;
const CTRL_TX_EN: u32 = 1 << 0;
const CTRL_RX_EN: u32 = 1 << 1;

/// CMSDK APB UART0, polled.
pub struct Uart {
    base: usize,
}

impl Uart {
    fn reg(&self, off: usize) -> *mut u32 {
        (self.base + off) as *mut u32
    }

    fn state(&self) -> u32 {
        // SAFETY: an MMIO register of UART0, which this driver owns (one instance, from init).
        unsafe { read_volatile(self.reg(STATE)) }
    }

    fn rx_ready(&self) -> bool {
        self.state() & STATE_RX_FULL != 0
    }

    #[allow(
        clippy::cast_possible_truncation,
        reason = "DATA holds the received byte in bits 7:0"
    )]
    fn read_byte(&self) -> u8 {
        // SAFETY: as in `state`; reading DATA pops the received byte.
        unsafe { read_volatile(self.reg(DATA)) as u8 }
    }

    fn write_byte(&self, b: u8) {
        while self.state() & STATE_TX_FULL != 0 {}
        // SAFETY: as in `state`; the holding register is free.
        unsafe { write_volatile(self.reg(DATA), u32::from(b)) }
    }
}

impl embedded_io::ErrorType for Uart {
    type Error = Infallible;
}

impl embedded_io::Read for Uart {
    /// Blocks until at least one byte has arrived, then returns every byte already waiting.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        if buf.is_empty() {
            return Ok(0);
        }
        while !self.rx_ready() {
            // Waiting for the host is not a hang: only a request being served can starve the
            // watchdog.
            feed_watchdog();
        }
        let mut n = 0;
        for slot in buf.iter_mut() {
            if !self.rx_ready() {
                break;
            }
            *slot = self.read_byte();
            n += 1;
        }
        Ok(n)
    }
}

impl embedded_io::Write for Uart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        for &b in buf {
            self.write_byte(b);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Infallible> {
        while self.state() & STATE_TX_FULL != 0 {}
        feed_watchdog();
        Ok(())
    }
}

/// Restarts the watchdog's count from WDOGLOAD (a write of WDOGINTCLR, which also clears its
/// interrupt).
#[inline]
pub fn feed_watchdog() {
    // SAFETY: an MMIO register of the watchdog, which only this module drives.
    unsafe { write_volatile((WDOG + WDOG_INTCLR) as *mut u32, 1) }
}

/// The watchdog's first expiry: a request ran [`crate::WATCHDOG_TIMEOUT_MS`] without a feed.
/// Logs it and resets (the second expiry would, too: RESEN).
#[exception]
unsafe fn NonMaskableInt() {
    crate::info!(crate::WATCHDOG_REPORT);
    SCB::sys_reset()
}

/// SysTick periods completed since the last [`CostClock::start`], counted by the exception.
static WRAPS: AtomicU32 = AtomicU32::new(0);
const RELOAD: u32 = 0x00FF_FFFF;
const PERIOD: u64 = RELOAD as u64 + 1;

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// SysTick counts (core clock) since `start`. The 24-bit counter wraps every 2^24 counts; the
/// SysTick exception counts the wraps, so a tick of any length reads right (saturating at
/// `u32::MAX`).
pub struct CostClock {
    _syst: SYST,
}

impl CostClock {
    fn new(mut syst: SYST) -> Self {
        syst.disable_counter();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_interrupt();
        syst.enable_counter();
        Self { _syst: syst }
    }
}

impl planner::serve::CostClock for CostClock {
    /// Restarts the count: the counter is cleared (which also restarts QEMU's count phase), so
    /// the same instructions always read the same count.
    fn start(&mut self) {
        cortex_m::interrupt::free(|_| {
            // SAFETY: a write to SYST_CVR (any value clears it); this clock owns SysTick.
            unsafe { (*SYST::PTR).cvr.write(0) };
            SCB::clear_pendst();
            WRAPS.store(0, Ordering::Relaxed);
        });
    }

    fn elapsed(&mut self) -> u32 {
        let (wraps, val) = cortex_m::interrupt::free(|_| {
            // With the exception masked, a wrap shows as a pending SysTick not yet counted. If
            // it is pending, `v2` was read after the wrap (whether the wrap came before `v1`
            // or between the reads); if not, `v1` was read before any uncounted wrap.
            let v1 = SYST::get_current();
            let pending = SCB::is_pendst_pending();
            let v2 = SYST::get_current();
            let w = WRAPS.load(Ordering::Relaxed);
            if pending {
                (w + 1, v2)
            } else {
                (w, v1)
            }
        });
        // Cleared to 0, then reloaded to RELOAD on the next count and counted down: the counts
        // since the clear are (PERIOD - val) mod PERIOD within the current period.
        let within = (PERIOD - u64::from(val)) % PERIOD;
        let total = u64::from(wraps) * PERIOD + within;
        u32::try_from(total).unwrap_or(u32::MAX)
    }
}

/// The board's peripherals, initialised.
pub struct Board {
    /// The serial port the planner's wire protocol runs on.
    pub uart: Uart,
    /// The clock that measures each tick's cost.
    pub clock: CostClock,
}

impl Board {
    /// Takes the core peripherals and sets up UART0 and SysTick. Call once.
    pub fn init() -> Self {
        let cp = cortex_m::Peripherals::take().unwrap_or_else(|| crate::twice());
        let uart = Uart { base: UART0 };
        // SAFETY: UART0's and the watchdog's registers; nothing else drives them.
        unsafe {
            write_volatile(uart.reg(BAUDDIV), CORE_HZ / BAUD);
            write_volatile(uart.reg(CTRL), CTRL_TX_EN | CTRL_RX_EN);
            let counts = CORE_HZ / 1000 * crate::WATCHDOG_TIMEOUT_MS;
            write_volatile((WDOG + WDOG_LOAD) as *mut u32, counts);
            write_volatile((WDOG + WDOG_CONTROL) as *mut u32, WDOG_INTEN | WDOG_RESEN);
        }
        Board {
            uart,
            clock: CostClock::new(cp.SYST),
        }
    }
}

/// External interrupts of the AN386 image (QEMU's `mps2-an386` NVIC has 32 IRQ lines).
pub const IRQS: usize = 32;

extern "C" {
    /// cortex-m-rt's default exception handler (link.x provides it).
    fn DefaultHandler();
}

/// The interrupt part of the vector table (cortex-m-rt feature `device`): the firmware enables
/// no interrupt, so all of the AN386's IRQs go to DefaultHandler. 32 entries instead of the 240
/// that cortex-m-rt reserves when it does not know the device (832 bytes of flash).
#[link_section = ".vector_table.interrupts"]
#[no_mangle]
#[used]
pub static __INTERRUPTS: [unsafe extern "C" fn(); IRQS] = [DefaultHandler; IRQS];

/// Ends the QEMU run with a successful exit status.
pub fn done() -> ! {
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}

/// Ends the QEMU run with a failing exit status.
pub fn fail() -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

/// Prints `panic`, then exits failing. Neither the message nor the location: reading either
/// keeps every panic site's location (the source file's absolute path, for the planner and the
/// protocol, which are outside this workspace) and the formatting of its arguments (`core::fmt`)
/// in the image: 4 696 B of flash with the zone belief (65 476 → 60 780 B), and an image whose
/// size grew by 12 B per character of the checkout's path. A planner panic is a bug (the
/// planner is written not to panic, and the host's fuzz and property tests look for one): find
/// it on the host with the same inputs (`tests/examples/tick_replay.rs`), or under QEMU's gdb
/// stub (`-s -S`, `break rust_begin_unwind`, `backtrace`).
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    let mut line = crate::log::Line::new();
    line.text("panic");
    line.emit();
    fail()
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    crate::info!(
        "hard fault: pc ",
        crate::log::Hex(frame.pc()),
        ", lr ",
        crate::log::Hex(frame.lr())
    );
    fail()
}
