//! `vigil planner --port DEV [--f32]`: the firmware's tick loop ([`planner::serve::run`]) on the
//! host, over a serial device or a pseudo-terminal. `vigil sil` starts it on its pty.
//!
//! It serves until the link closes (the host closed its end: EOF or an I/O error), then exits
//! with status 0 after end of stream and 1 after an I/O error, with the reason on stderr.

use std::time::Duration;

use embedded_io_adapters::std::FromStd;
use hil_sim::link::port::BlockingPort;
use hil_sim::link::MicrosClock;
use planner::serve::{run, ServeError, Server};
use planner::Kernel;
use protocol::{Key, LinkAuth, RecvError, Role, Transport};
use serialport::{SerialPort, TTYPort};

fn serve<F: Kernel>(port: TTYPort, key: &Key) -> Result<(), String> {
    let auth = LinkAuth::new(Role::Planner, key);
    let mut transport = Transport::new(FromStd::new(BlockingPort(port)), auth);
    let mut server = Server::<F>::new();
    let mut clock = MicrosClock::default();
    match run(&mut transport, &mut server, &mut clock) {
        Ok(never) => match never {},
        Err(ServeError::Recv(RecvError::Eof)) => Ok(()),
        Err(e) => Err(format!("link closed: {e}")),
    }
}

/// Opens `device` and serves until the link closes.
pub fn main(device: &str, baud: u32, f32: bool, key: &Key) -> Result<(), String> {
    let mut port = serialport::new(device, baud)
        .open_native()
        .map_err(|e| format!("{device}: {e}"))?;
    port.set_timeout(Duration::from_secs(3600))
        .map_err(|e| format!("{device}: {e}"))?;
    if f32 {
        serve::<f32>(port, key)
    } else {
        serve::<f64>(port, key)
    }
}
