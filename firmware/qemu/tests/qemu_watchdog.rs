//! The watchdog under QEMU: a tick that never ends resets the board, and the host then gets a
//! clean new session: its Hello is answered, a new Config is accepted and ticks are served.
//!
//! The stuck tick is `firmware/mcu/src/bin/stuck.rs`, a test program built next to the
//! firmware: the firmware's board glue, watchdog and tick loop, with a cost clock whose third
//! start after each boot never returns (the shipped image has no such path). Nothing here is
//! timed: the test waits, within generous limits, for what the firmware prints and answers.
//! The watchdog fires after `firmware::WATCHDOG_TIMEOUT_MS` of emulated time.

use std::time::{Duration, Instant};

use embedded_io_adapters::std::FromStd;
use planner::wire::emit_config;
use protocol::{ConfigSplitter, Hello, Key, LinkAuth, Message, Role, Transport};
use qemu_link::{program_path, QemuLink};
use vigil_test_support::scenario::{mission, wire_input, Size};

/// The lines the stuck program and the firmware's watchdog handler print.
const BANNER: &str = "stuck: serving";
const HANG: &str = "stuck: tick 3 hangs";
const WATCHDOG: &str = "watchdog: a request ran past its timeout; resetting";

/// Waits until the console has shown `line` `n` times (or `limit` passed: then fails).
fn wait_for(link: &QemuLink, line: &str, n: usize, limit: Duration) {
    let start = Instant::now();
    loop {
        let seen = link.console().iter().filter(|l| l.contains(line)).count();
        if seen >= n {
            return;
        }
        assert!(
            start.elapsed() < limit,
            "{line:?} seen {seen} of {n} times; console: {:#?}",
            link.console()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

struct Host {
    t: Transport<FromStd<QemuLink>>,
    seq: u32,
}

impl Host {
    fn ask(&mut self, msg: &Message) -> Message {
        self.seq += 1;
        self.t.send(self.seq, msg).unwrap();
        let (h, m) = self.t.recv().expect("an answer");
        assert_eq!(h.seq, self.seq, "the answer echoes the request's seq");
        m
    }

    /// Hello, the Config transfer and `ticks` ticks, each answered as it should be.
    fn session(&mut self, ticks: u32) {
        let (cfg, robots, circles) = mission(Size(4, 2, 1, 1), 1);
        // A fresh nonce per session (the image has no key: the insecure all-zero one).
        let nonce = [u8::try_from(self.seq % 251).unwrap_or(0) + 1; 16];
        let m = self.ask(&Message::Hello(Hello::new(nonce)));
        assert!(matches!(m, Message::HelloAck(_)), "{m:?}");
        let wire = emit_config(&cfg).unwrap();
        let parts: Vec<Message> = ConfigSplitter::new(&wire).unwrap().collect();
        let (last, first) = parts.split_last().unwrap();
        for part in first {
            self.seq += 1;
            self.t.send(self.seq, part).unwrap();
        }
        let m = self.ask(last);
        assert!(matches!(m, Message::ConfigAck(_)), "{m:?}");
        for k in 0..ticks {
            let m = self.ask(&Message::TickInput(wire_input(
                k, cfg.dt, &robots, &circles,
            )));
            let Message::TickOutput(out) = m else {
                panic!("tick {k}: {m:?}")
            };
            assert_eq!(out.commands.len(), robots.len());
        }
    }
}

#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn a_stuck_tick_resets_the_board_and_a_new_session_is_served() {
    let Some(elf) = qemu_link::firmware_for_test("the watchdog test") else {
        return;
    };
    let link = QemuLink::boot(&program_path(&elf, "stuck")).expect("boot QEMU");
    let mut host = Host {
        t: Transport::new(
            FromStd::new(link),
            LinkAuth::new(Role::Host, &Key::INSECURE),
        ),
        seq: 0,
    };
    // Two ticks are served; the third hangs.
    host.session(2);
    let (cfg, robots, circles) = mission(Size(4, 2, 1, 1), 1);
    host.seq += 1;
    let stuck = Message::TickInput(wire_input(2, cfg.dt, &robots, &circles));
    host.t.send(host.seq, &stuck).unwrap();
    let link = host.t.inner_mut().inner_mut();
    wait_for(link, HANG, 1, Duration::from_secs(30));
    // The watchdog fires, the board resets and boots again.
    wait_for(link, WATCHDOG, 1, Duration::from_secs(120));
    wait_for(link, BANNER, 2, Duration::from_secs(30));
    let console = link.console();
    let hang_at = console.iter().position(|l| l.contains(HANG)).unwrap();
    let reset_at = console.iter().position(|l| l.contains(WATCHDOG)).unwrap();
    assert!(hang_at < reset_at, "{console:#?}");
    // A clean new session: Hello, a new Config, ticks served.
    host.session(2);
    // The stuck tick was never answered: nothing else arrived.
    let link = host.t.inner_mut().inner_mut();
    assert_eq!(
        link.console()
            .iter()
            .filter(|l| l.contains(WATCHDOG))
            .count(),
        1,
        "{:#?}",
        link.console()
    );
}
