//! NUCLEO-F446RE: STM32F446RE (Cortex-M4F, 512 KiB flash, 128 KiB SRAM) at 180 MHz from the
//! ST-LINK's 8 MHz clock output (HSE bypass).
//!
//! - USART2 on PA2 (TX) / PA3 (RX) is the line: it is wired to the ST-LINK's virtual COM port,
//!   so the board's USB cable carries it (`/dev/ttyACM*` on the host). 115 200 Bd, 8N1, polled.
//! - The DWT cycle counter (32 bits at the core clock, wrapping after 23.8 s) is the cost
//!   clock: `Telemetry.cost` is in CPU cycles.
//! - The IWDG (independent watchdog, on the 32 kHz LSI) resets the board when a request is
//!   served for longer than [`crate::WATCHDOG_TIMEOUT_MS`]: the UART's wait for a byte and
//!   every flushed reply feed it.
//! - Logs go out over RTT with defmt (`probe-rs run` shows them); a panic is printed the same
//!   way by panic-probe, which then halts the core for the debugger.

use core::convert::Infallible;

use cortex_m::peripheral::{DCB, DWT, SCB};
use defmt_rtt as _;
use panic_probe as _;
use stm32f4xx_hal::nb;
use stm32f4xx_hal::pac::{self, USART2};
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::rcc::Config;
use stm32f4xx_hal::serial::Serial;
use stm32f4xx_hal::watchdog::IndependentWatchdog;

/// The board's name in logs.
pub const NAME: &str = "NUCLEO-F446RE";
/// Core clock, Hz.
pub const CORE_HZ: u32 = 180_000_000;
/// Line rate of the virtual COM port.
pub const BAUD: u32 = 115_200;

/// USART2, polled. Overrun, framing, noise and parity errors drop the byte and are counted:
/// the protocol's CRC then rejects the frame it belonged to.
pub struct Uart {
    serial: Serial<USART2, u8>,
    line_errors: u32,
    watchdog: IndependentWatchdog,
}

impl Uart {
    /// Bytes dropped because of a line error since boot.
    pub fn line_errors(&self) -> u32 {
        self.line_errors
    }

    fn try_read(&mut self) -> Option<u8> {
        match self.serial.read() {
            Ok(b) => Some(b),
            Err(nb::Error::WouldBlock) => None,
            Err(nb::Error::Other(_)) => {
                self.line_errors = self.line_errors.wrapping_add(1);
                None
            }
        }
    }
}

impl embedded_io::ErrorType for Uart {
    type Error = Infallible;
}

impl embedded_io::Read for Uart {
    /// Blocks until at least one byte has arrived, then returns every byte already waiting.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
        let Some((first, rest)) = buf.split_first_mut() else {
            return Ok(0);
        };
        *first = loop {
            if let Some(b) = self.try_read() {
                break b;
            }
            // Waiting for the host is not a hang.
            self.watchdog.feed();
        };
        let mut n = 1;
        for slot in rest {
            match self.try_read() {
                Some(b) => *slot = b,
                None => break,
            }
            n += 1;
        }
        Ok(n)
    }
}

impl embedded_io::Write for Uart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
        for &b in buf {
            // Transmission cannot fail on this USART; the error type is shared with receive.
            let _ = nb::block!(self.serial.write(b));
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Infallible> {
        let _ = nb::block!(self.serial.flush());
        self.watchdog.feed();
        Ok(())
    }
}

/// CPU cycles since `start`, from the DWT cycle counter.
pub struct CostClock {
    start: u32,
}

impl CostClock {
    fn new(mut dcb: DCB, mut dwt: DWT) -> Self {
        dcb.enable_trace();
        DWT::unlock();
        dwt.enable_cycle_counter();
        Self { start: 0 }
    }
}

impl planner::serve::CostClock for CostClock {
    fn start(&mut self) {
        self.start = DWT::cycle_count();
    }

    /// Wrapping difference: exact for ticks shorter than 2^32 cycles (23.8 s).
    fn elapsed(&mut self) -> u32 {
        DWT::cycle_count().wrapping_sub(self.start)
    }

    /// The cycle counter when the Hello arrived (180 MHz since boot: when the host started
    /// its run, to 5.6 ns). Varies from boot to boot in practice, with no guarantee; the
    /// F446's hardware RNG is not used yet (SPEC.md §4.1).
    fn entropy(&mut self) -> u64 {
        u64::from(DWT::cycle_count())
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
    /// Clocks (180 MHz), USART2 and the cycle counter. Call once.
    pub fn init() -> Self {
        let dp = pac::Peripherals::take().expect("Board::init is called once");
        let cp = cortex_m::Peripherals::take().expect("Board::init is called once");
        let mut rcc = dp.RCC.freeze(
            Config::hse(8.MHz())
                .bypass_hse_oscillator()
                .sysclk(CORE_HZ.Hz()),
        );
        let gpioa = dp.GPIOA.split(&mut rcc);
        let serial = dp
            .USART2
            .serial((gpioa.pa2, gpioa.pa3), BAUD.bps(), &mut rcc)
            .expect("115200 Bd is reachable from the APB1 clock");
        let mut watchdog = IndependentWatchdog::new(dp.IWDG);
        watchdog.start(crate::WATCHDOG_TIMEOUT_MS.millis());
        Board {
            uart: Uart {
                serial,
                line_errors: 0,
                watchdog,
            },
            clock: CostClock::new(cp.DCB, cp.DWT),
        }
    }
}

/// Stops the program: the core sleeps, RTT stays readable.
pub fn done() -> ! {
    defmt::info!("done");
    loop {
        cortex_m::asm::wfi();
    }
}

/// Reports the failure over RTT and resets the board, which comes back waiting for Hello.
pub fn fail() -> ! {
    defmt::error!("the tick loop stopped; resetting");
    SCB::sys_reset()
}
