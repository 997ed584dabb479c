//! Conformance to protocol/SPEC.md (issue #14, item 4): one script of requests, each with the
//! answer the spec prescribes, run against both planners that ship: `vigil planner` (the f64
//! tick loop, its own process, over a pseudo-terminal, keyed with `--key FILE`) and the
//! firmware under QEMU (f32, keyed with a key record through QEMU's loader). Both must give
//! every answer the spec gives, and the same answers as each other (kinds, Nack codes and
//! details, ConfigAck CRCs, command counts, HelloAck capacities).
//!
//! The rules checked, by SPEC section: §5.1 Hello (version, capacities; another version's
//! Hello Nacked `UnsupportedVersion`); §5.3 Config transfer (a chunk with no transfer is
//! `BadChunk`; ConfigAck echoes the ConfigBegin's CRC; an invalid Config is `InvalidConfig`
//! naming the field, and the old Config stays); §5.2 bounds (`solver.max_iterations` above 64);
//! §5.4 ticks (one command per robot, a trace per target; a tick before any Config is
//! `NotConfigured`; time not later is `InvalidInput`; the wrong robot count is `InvalidInput`);
//! §5.8 staleness (an old seq is `StaleSequence`, a refused tick does not move the mark); §5.7
//! Heartbeat (answered, echoing its seq); §3 and §4 (a frame of another version, a bad CRC, a
//! frame under another key, a message the planner never receives: no answer at all); §5.8 a
//! Config without targets (accepted, the robots stand still).
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: small robot indices and tick numbers"
)]

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use embedded_io_adapters::std::FromStd;
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use planner::model::{Config, SensingZone, TargetPrior};
use planner::serve::Detail;
use planner::wire::emit_config;
use protocol::auth::key_record;
use protocol::frame::{cobs_encode, FRAME_CRC};
use protocol::units::cm_from_m;
use protocol::{
    encode_frame, Capacities, ConfigSplitter, Hello, Key, LinkAuth, Message, NackCode, RobotInput,
    Role, TickInput, Transport, MAX_FRAME_LEN, PROTOCOL_VERSION,
};
use qemu_link::QemuLink;
use serialport::{SerialPort, TTYPort};

/// The team key both planners are given.
const TEAM: Key = Key([0xA7; 32]);

/// What a request got back, reduced to what the spec fixes (no costs, no nonces, no floats
/// that differ between f32 and f64).
#[derive(Debug, Clone, PartialEq)]
enum Answer {
    HelloAck {
        version: u8,
        capacities: Capacities,
    },
    Nack(NackCode, String),
    ConfigAck(u32),
    Tick {
        commands: usize,
        traces: usize,
        still: bool,
    },
    Heartbeat,
}

struct Peer<T: Read + Write> {
    t: Transport<FromStd<T>>,
    seq: u32,
}

impl<T: Read + Write> Peer<T> {
    fn new(io: T) -> Self {
        Peer {
            t: Transport::new(FromStd::new(io), LinkAuth::new(Role::Host, &TEAM)),
            seq: 0,
        }
    }

    /// Sends `msg` with the next seq and returns its answer, which must echo the seq.
    fn ask(&mut self, msg: &Message) -> Answer {
        self.seq += 1;
        self.t.send(self.seq, msg).expect("send");
        self.answer()
    }

    /// The next answer, which must echo the last seq sent.
    fn answer(&mut self) -> Answer {
        let (h, m) = self.t.recv().expect("an answer within the read timeout");
        assert_eq!(
            h.seq, self.seq,
            "the answer echoes the request's seq: {m:?}"
        );
        match m {
            Message::HelloAck(a) => Answer::HelloAck {
                version: a.protocol_version,
                capacities: a.capacities,
            },
            // The firmware sends an error's code, `vigil planner` its text: both read as the text.
            Message::Nack(n) => Answer::Nack(n.code, Detail(&n.detail).to_string()),
            Message::ConfigAck(a) => Answer::ConfigAck(a.crc32),
            Message::TickOutput(out) => Answer::Tick {
                commands: out.commands.len(),
                traces: out.telemetry.trace.len(),
                still: out.commands.iter().all(|c| c.vel_mm_s == [0, 0]),
            },
            Message::Heartbeat => Answer::Heartbeat,
            other => panic!("a planner sent {other:?}"),
        }
    }

    /// A Config transfer; the answer to its last chunk.
    fn configure(&mut self, config: &protocol::Config) -> Answer {
        let parts: Vec<Message> = ConfigSplitter::new(config).unwrap().collect();
        let (last, first) = parts.split_last().unwrap();
        for p in first {
            self.seq += 1;
            self.t.send(self.seq, p).unwrap();
        }
        self.ask(last)
    }

    /// Raw bytes on the line; nothing may answer them: the next answer is the Heartbeat's.
    fn unanswered(&mut self, bytes: &[u8]) -> Answer {
        self.t.inner_mut().inner_mut().write_all(bytes).unwrap();
        self.ask(&Message::Heartbeat)
    }
}

/// The COBS bytes and delimiter of a raw frame `tag ‖ 01 ‖ body ‖ (junk trailer) ‖ CRC`.
fn raw_frame(tag: u8, body: &[u8]) -> Vec<u8> {
    let mut raw = vec![tag, 0x01];
    raw.extend_from_slice(body);
    raw.extend_from_slice(&[0x00, 0x01, 1, 2, 3, 4, 5, 6, 7, 8]);
    let crc = FRAME_CRC.checksum(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut out = vec![0; raw.len() + raw.len() / 254 + 2];
    let n = cobs_encode(&raw, &mut out).unwrap();
    out.truncate(n);
    out.push(0);
    out
}

fn mission(n: usize) -> Config<f64> {
    let mut c = Config::<f64>::new(n, 0.1, 1.0);
    c.w_control = 1e-3;
    c.targets
        .push(TargetPrior {
            mean: Vector4::new(2.0, 1.0, 0.1, 0.0),
            cov: Matrix4::identity(),
        })
        .unwrap();
    c.sensing_zones
        .push(SensingZone {
            mean: Vector2::new(0.0, 3.0),
            cov: Matrix2::identity() * 0.1,
            radius: 0.5,
            eps: 0.1,
        })
        .unwrap();
    c
}

fn tick(time_ms: u32, robots: usize) -> Message {
    let mut t = TickInput {
        time_ms,
        ..TickInput::default()
    };
    for i in 0..robots {
        t.robots
            .push(RobotInput {
                pos_cm: [cm_from_m(i as f32 - 1.0), cm_from_m(-0.5)],
                vel_mm_s: [0, 0],
                sensor_ok: true,
                link_ok: true,
            })
            .unwrap();
    }
    Message::TickInput(t)
}

/// The script: each request and the answer the spec prescribes. Returns the answers.
fn script<T: Read + Write>(p: &mut Peer<T>) -> Vec<Answer> {
    let mut got = Vec::new();
    let mut check = |what: &str, answer: Answer, want: &dyn Fn(&Answer) -> bool| {
        assert!(want(&answer), "{what}: {answer:?}");
        got.push(answer);
    };
    // §5.1: a Hello (its session is in force from the host's next frame, the Heartbeat); then a
    // Hello asking for another version, Nacked in that session (before a session is in force
    // a planner's answer carries the team key's counter 0, which no host accepts).
    check("Hello", p.ask(&Message::Hello(Hello::new([2; 16]))), &|a| {
        *a == Answer::HelloAck {
            version: PROTOCOL_VERSION,
            capacities: Capacities::THIS,
        }
    });
    // §5.7 and §5.4: before any Config.
    check("Heartbeat", p.ask(&Message::Heartbeat), &|a| {
        *a == Answer::Heartbeat
    });
    let old = Message::Hello(Hello {
        protocol_version: 3,
        nonce_h: [1; 16],
    });
    check("another version's Hello", p.ask(&old), &|a| {
        matches!(a, Answer::Nack(NackCode::UnsupportedVersion, _))
    });
    check("a tick before a Config", p.ask(&tick(0, 3)), &|a| {
        matches!(a, Answer::Nack(NackCode::NotConfigured, _))
    });
    // §5.3: a chunk with no transfer; a valid Config; an invalid one (the old one stays).
    let chunk = ConfigSplitter::new(&emit_config(&mission(3)).unwrap())
        .unwrap()
        .nth(1)
        .unwrap();
    check("a chunk with no transfer", p.ask(&chunk), &|a| {
        matches!(a, Answer::Nack(NackCode::BadChunk, _))
    });
    let good = emit_config(&mission(3)).unwrap();
    let crc = FRAME_CRC.checksum(&postcard_bytes(&good));
    check("a valid Config", p.configure(&good), &|a| {
        *a == Answer::ConfigAck(crc)
    });
    let mut bad = good.clone();
    bad.sensing_zones[0].cov = [0.1, 0.5, 0.1];
    check(
        "a Config whose covariance is not PD",
        p.configure(&bad),
        &|a| {
            *a == Answer::Nack(
                NackCode::InvalidConfig,
                "sensing_zones[0].cov: not positive definite".into(),
            )
        },
    );
    let mut greedy = good.clone();
    greedy.solver.max_iterations = 65_535;
    check(
        "a Config asking 65 535 iterations",
        p.configure(&greedy),
        &|a| matches!(a, Answer::Nack(NackCode::InvalidConfig, d) if d.starts_with("solver.max_iterations")),
    );
    // §5.4 and §5.8: ticks of the Config in force (the valid one).
    check("a tick", p.ask(&tick(100, 3)), &|a| {
        matches!(
            a,
            Answer::Tick {
                commands: 3,
                traces: 1,
                ..
            }
        )
    });
    let last = p.seq;
    p.seq -= 1;
    check("an old seq", p.ask(&tick(300, 3)), &|a| {
        matches!(a, Answer::Nack(NackCode::StaleSequence, _))
    });
    p.seq = last;
    check("a time not later", p.ask(&tick(100, 3)), &|a| {
        matches!(a, Answer::Nack(NackCode::InvalidInput, _))
    });
    check("the wrong robot count", p.ask(&tick(200, 2)), &|a| {
        matches!(a, Answer::Nack(NackCode::InvalidInput, _))
    });
    check("the next tick after refusals", p.ask(&tick(200, 3)), &|a| {
        matches!(a, Answer::Tick { commands: 3, .. })
    });
    // §3, §4: frames no planner answers.
    let other_version = raw_frame((3 << 4) | 7, &[]);
    check(
        "a frame of another version",
        p.unanswered(&other_version),
        &|a| *a == Answer::Heartbeat,
    );
    let mut bad_crc = raw_frame((PROTOCOL_VERSION << 4) | 7, &[]);
    bad_crc[2] ^= 0x10;
    check("a bad CRC", p.unanswered(&bad_crc), &|a| {
        *a == Answer::Heartbeat
    });
    let mut stranger = LinkAuth::new(Role::Host, &Key([0x11; 32]));
    let mut forged = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(
        &Message::Hello(Hello::new([3; 16])),
        999,
        &mut stranger,
        &mut forged,
    )
    .unwrap();
    check(
        "a Hello under another key",
        p.unanswered(&forged[..n]),
        &|a| *a == Answer::Heartbeat,
    );
    let tick_output = raw_frame((PROTOCOL_VERSION << 4) | 5, &[0, 0, 0, 0, 0, 0, 0, 0, 0]);
    check(
        "a TickOutput sent to the planner",
        p.unanswered(&tick_output),
        &|a| *a == Answer::Heartbeat,
    );
    // §5.8: a Config without targets holds the robots still.
    let mut empty = mission(2);
    empty.targets.clear();
    let empty = emit_config(&empty).unwrap();
    check("a Config without targets", p.configure(&empty), &|a| {
        matches!(a, Answer::ConfigAck(_))
    });
    check("its tick", p.ask(&tick(0, 2)), &|a| {
        *a == Answer::Tick {
            commands: 2,
            traces: 0,
            still: true,
        }
    });
    got
}

/// A Config's postcard bytes (what ConfigBegin's CRC covers).
fn postcard_bytes(c: &protocol::Config) -> Vec<u8> {
    ConfigSplitter::new(c)
        .unwrap()
        .filter_map(|m| match m {
            Message::ConfigChunk(ch) => Some(ch.data.to_vec()),
            _ => None,
        })
        .flatten()
        .collect()
}

/// The `vigil` binary beside this test's executable.
fn host_binary() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(Path::parent).unwrap();
    let host = dir.join("vigil");
    assert!(
        host.is_file(),
        "{} is missing: cargo test --workspace builds it",
        host.display()
    );
    host
}

struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn host_planner_answers() -> Vec<Answer> {
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("team.key");
    std::fs::write(&key, hil_sim::link::keys::key_file_text(&TEAM)).unwrap();
    let (mut master, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
    master.set_timeout(Duration::from_secs(10)).unwrap();
    let name = slave.name().unwrap();
    let _planner = Killed(
        Command::new(host_binary())
            .args(["planner", "--key"])
            .arg(&key)
            .args(["--port", &name])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut peer = Peer::new(master);
    script(&mut peer)
}

#[test]
fn host_planner_and_the_qemu_firmware_answer_as_the_spec_says_and_alike() {
    let host = host_planner_answers();
    let Some(elf) = qemu_link::firmware_for_test("the conformance suite") else {
        return;
    };
    let mut link = QemuLink::boot_keyed(&elf, Some(&key_record(&TEAM))).expect("boot QEMU");
    link.set_read_timeout(Duration::from_secs(20));
    let firmware = script(&mut Peer::new(link));
    assert_eq!(
        host, firmware,
        "vigil planner and firmware answered differently"
    );
    eprintln!(
        "conformance: {} requests, vigil planner and QEMU firmware answered alike",
        firmware.len()
    );
}
