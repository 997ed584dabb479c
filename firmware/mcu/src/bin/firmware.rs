//! The planner on the board: board init, then the same tick loop as the host's
//! (`planner::serve::run`), with `f32`.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use firmware::board::{self, Board};
use firmware::{info, stack, Watched};
use planner::serve::{run, Server};
use protocol::Transport;

#[entry]
fn main() -> ! {
    stack::paint();
    let Board { uart, mut clock } = Board::init();
    // The server (planner workspace) and the transport (frame buffers) live in statics, not
    // on the stack: `singleton!` places them in .bss and hands out the only `&'static mut`.
    let server: &'static mut Server<f32> =
        cortex_m::singleton!(: Server<f32> = Server::new()).expect("main runs once");
    let link: &'static mut Transport<Watched<board::Uart>> =
        cortex_m::singleton!(: Transport<Watched<board::Uart>> = Transport::new(Watched::new(uart)))
            .expect("main runs once");
    info!(
        "vigil firmware {} on {}: serving; {} bytes of stack painted",
        env!("CARGO_PKG_VERSION"),
        board::NAME,
        stack::size() as u32
    );
    // `run` returns only when the link fails: the UART's error type is `Infallible` and its
    // `read` blocks, so only an encode failure of a reply gets here.
    let Err(e) = run(link, server, &mut clock);
    match e {
        planner::serve::ServeError::Recv(_) => info!("tick loop stopped: receive"),
        planner::serve::ServeError::Send(_) => info!("tick loop stopped: send"),
    }
    board::fail()
}
