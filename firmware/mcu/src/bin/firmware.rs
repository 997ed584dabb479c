//! The planner on the board: board init, then the same tick loop as the host's
//! (`planner::serve::run`), with `f32`.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use firmware::board::{self, Board, CostClock};
use firmware::{info, stack, Watched};
use planner::serve::{run, ServeError, Server};
use protocol::{Key, LinkAuth, Role, Transport};

type Link = Transport<Watched<board::Uart>>;

#[entry]
fn main() -> ! {
    stack::paint();
    let Board { uart, mut clock } = Board::init();
    let key = match firmware::key::team_key() {
        Ok(k) => {
            info!("team key: provisioned");
            k
        }
        Err(e) => {
            info!("team key: ", e, ": serving the insecure all-zero key");
            Key::INSECURE
        }
    };
    let auth = LinkAuth::new(Role::Planner, &key);
    // The server (planner workspace) and the transport (frame buffers) live in statics, not
    // on the stack: `singleton!` places them in .bss and hands out the only `&'static mut`.
    let server: &'static mut Server<f32> =
        cortex_m::singleton!(: Server<f32> = Server::new()).unwrap_or_else(|| firmware::twice());
    let link: &'static mut Link =
        cortex_m::singleton!(: Link = Transport::new(Watched::new(uart), auth))
            .unwrap_or_else(|| firmware::twice());
    info!(
        "vigil firmware ",
        env!("CARGO_PKG_VERSION"),
        " on ",
        board::NAME,
        ": serving; ",
        u32::try_from(stack::size()).unwrap_or(u32::MAX),
        " bytes of stack painted"
    );
    serve(link, server, &mut clock)
}

/// The tick loop in a frame of its own, so that `main`'s one-off temporaries are not part of
/// the stack every request pays for.
#[inline(never)]
fn serve(link: &mut Link, server: &mut Server<f32>, clock: &mut CostClock) -> ! {
    // `run` returns only when the link fails: the UART's error type is `Infallible` and its
    // `read` blocks, so only an encode failure of a reply gets here.
    let Err(e) = run(link, server, clock);
    match e {
        ServeError::Recv(_) => info!("tick loop stopped: receive"),
        ServeError::Send(_) => info!("tick loop stopped: send"),
    }
    board::fail()
}
