//! Fault injection and the robots' failsafe over the in-process link, where both ends can be
//! observed: the planner's own decoder and every TickOutput the planner wrote.
#![allow(
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    reason = "a stopped robot applies exactly [0, 0]; tick indices are small"
)]

use std::collections::HashMap;
use std::time::Duration;

use hil_sim::link::inproc::InProcLink;
use hil_sim::link::{Link, LinkError, LinkKind, LinkStats};
use hil_sim::mission::FailsafeKind;
use hil_sim::report::output::write_all;
use hil_sim::scenario::{Scenario, DEFAULT_SCENARIO};
use hil_sim::session::{run, Answer, EventKind, RunLog, RunOptions};
use nalgebra::Vector2;
use protocol::units::mps_from_mm_s;
use protocol::{Header, Message, TickOutput};

/// fig3 with robots that hold without a command, so that "no command, no motion" can be
/// checked; the default retreat is checked by its own test below.
fn fig3() -> Scenario {
    let mut s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
    s.mission.limits.failsafe = Some(FailsafeKind::Hold);
    s
}

fn opts(s: &Scenario, ticks: u32, max_missed: u32) -> RunOptions {
    RunOptions {
        ticks,
        timeout: Duration::from_millis(50),
        max_consecutive_timeouts: max_missed,
        ..RunOptions::for_scenario(s)
    }
}

fn faulty_run(spec: &str, ticks: u32, max_missed: u32) -> (Scenario, RunLog, InProcLink<f64>) {
    let s = fig3();
    let o = opts(&s, ticks, max_missed);
    let mut link = InProcLink::<f64>::with_faults(spec.parse().unwrap(), o.seed);
    let log = run(&s, &mut link, &o, &mut |_| {}).unwrap();
    (s, log, link)
}

/// A planner's command for one robot as the world applies it (m/s, clamped).
/// The velocity `robot` applied the tick before tick `k` (at rest before the first).
fn prev_applied(log: &RunLog, k: usize, robot: usize) -> [f64; 2] {
    k.checked_sub(1)
        .map_or([0.0, 0.0], |j| log.ticks[j].robots[robot].applied)
}

/// The planner's command to `robot` as the robot applies it, moving at `prev` (its velocity
/// applied the tick before), within the scenario's limits.
fn as_applied(out: &TickOutput, robot: usize, prev: [f64; 2], s: &Scenario) -> [f64; 2] {
    let u = out.commands[robot]
        .vel_mm_s
        .map(|v| f64::from(mps_from_mm_s(v)));
    let a = hil_sim::world::within_limits(
        Vector2::from(u),
        Vector2::from(prev),
        &s.mission.limits(),
        s.mission.dt,
    );
    [a.x, a.y]
}

#[test]
fn corrupted_frames_are_all_detected_and_never_applied() {
    let (s, log, link) = faulty_run("corrupt=0.2", 200, 0);
    assert_eq!(log.ticks.len(), 200);

    // Both directions were hit, and every corrupted frame was rejected by the decoder that
    // received it: one decoder error per corruption, on each end.
    let f = log.link_stats.faults;
    assert!(f.to_planner.corrupted >= 20, "{f:?}");
    assert!(f.to_host.corrupted >= 20, "{f:?}");
    assert_eq!(
        f.total().dropped + f.total().duplicated + f.total().delayed,
        0
    );
    assert_eq!(
        u64::from(log.link_stats.decoder.errors()),
        f.to_host.corrupted,
        "host decoder {:?}",
        log.link_stats.decoder
    );
    let planner_dec = link.planner_decoder_stats();
    assert_eq!(
        u64::from(planner_dec.errors()),
        f.to_planner.corrupted,
        "planner decoder {planner_dec:?}"
    );

    // What the planner sent, by the seq it answered.
    let sent: HashMap<u32, &TickOutput> = link
        .planner_replies()
        .iter()
        .map(|(seq, out)| (*seq, out))
        .collect();
    let mut applied_planned = 0;
    let mut failsafe_ticks = 0;
    for (k, (t, x)) in log.ticks.iter().zip(&log.exchanges).enumerate() {
        let planned = sent.get(&x.seq);
        match &x.output {
            // What the host accepted is exactly what the planner sent for this tick.
            Some(got) => assert_eq!(Some(&got), planned, "tick {}", t.tick),
            None => failsafe_ticks += 1,
        }
        for (i, r) in t.robots.iter().enumerate() {
            if r.applied == [0.0, 0.0] {
                continue;
            }
            let out =
                planned.unwrap_or_else(|| panic!("tick {} robot {i} moved unplanned", t.tick));
            assert!(
                x.output.is_some(),
                "tick {}: robot {i} moved without a received command",
                t.tick
            );
            assert_eq!(
                r.applied,
                as_applied(out, i, prev_applied(&log, k, i), &s),
                "tick {} robot {i}",
                t.tick
            );
            applied_planned += 1;
        }
    }
    assert!(applied_planned > 300, "{applied_planned} commands applied");
    assert!(failsafe_ticks > 20, "{failsafe_ticks} ticks in failsafe");
    assert_eq!(failsafe_ticks, log.timeouts as usize);

    // ticks.csv says the same: each row's (ux, uy) is the planner's command or zero.
    let dir = tempfile::tempdir().unwrap();
    write_all(dir.path(), &log, &s).unwrap();
    let mut rows = csv::Reader::from_path(dir.path().join("ticks.csv")).unwrap();
    let mut n = 0;
    for rec in rows.records() {
        let rec = rec.unwrap();
        let tick: usize = rec[0].parse().unwrap();
        let robot: usize = rec[2].parse().unwrap();
        let (ux, uy) = (&rec[5], &rec[6]);
        let zero = ux.trim_start_matches('-') == "0.000" && uy.trim_start_matches('-') == "0.000";
        let matches_sent = sent.get(&log.exchanges[tick].seq).is_some_and(|out| {
            let u = as_applied(out, robot, prev_applied(&log, tick, robot), &s);
            log.exchanges[tick].output.is_some()
                && format!("{:.3}", u[0]) == ux
                && format!("{:.3}", u[1]) == uy
        });
        assert!(
            zero || matches_sent,
            "ticks.csv tick {tick} robot {robot}: {ux} {uy}"
        );
        n += 1;
    }
    assert_eq!(n, 200 * s.robots.len());
}

#[test]
fn the_same_seed_injects_the_same_faults() {
    let (_, a, _) = faulty_run("corrupt=0.1,drop=0.1,dup=0.1", 40, 0);
    let (_, b, _) = faulty_run("corrupt=0.1,drop=0.1,dup=0.1", 40, 0);
    assert_eq!(a.link_stats.faults, b.link_stats.faults);
    // The same inputs and the same commands tick by tick (the telemetry's cost is wall time).
    let key = |l: &RunLog| -> Vec<_> {
        l.exchanges
            .iter()
            .map(|x| {
                (
                    x.seq,
                    x.input.clone(),
                    x.output.as_ref().map(|o| o.commands.clone()),
                )
            })
            .collect()
    };
    assert_eq!(key(&a), key(&b));
    let t = a.link_stats.faults.total();
    assert!(
        t.dropped > 0 && t.corrupted > 0 && t.duplicated > 0,
        "{t:?}"
    );
}

#[test]
fn an_outage_stops_every_robot_at_once_and_tracking_resumes_after_it() {
    let (s, log, _) = faulty_run("outage=100..120", 200, 0);
    assert_eq!(log.ticks.len(), 200);
    let moving = |k: usize| log.ticks[k].robots.iter().any(|r| r.applied != [0.0, 0.0]);
    assert!(moving(99), "the robots move before the outage");
    for k in 100..120 {
        let t = &log.ticks[k];
        assert_eq!(t.answer, Answer::NoReply, "tick {k}");
        assert!(t.robots.iter().all(|r| r.applied == [0.0, 0.0]), "tick {k}");
        for robot in 0..s.robots.len() {
            assert!(
                log.events.iter().any(|e| e.tick == k as u32
                    && e.robot == robot
                    && e.kind == EventKind::NoReplyFailsafe),
                "tick {k} robot {robot}: no failsafe event"
            );
        }
    }
    // The first tick after the outage is answered and every robot resumes.
    assert!(matches!(log.ticks[120].answer, Answer::Planned(_)));
    let resumed: Vec<_> = log
        .events
        .iter()
        .filter(|e| e.kind == EventKind::FailsafeResumed)
        .collect();
    assert_eq!(resumed.len(), s.robots.len());
    assert!(resumed
        .iter()
        .all(|e| e.tick == 120 && e.detail == "after 20 ticks stopped"));
    assert!(moving(120), "commands non-zero again after the outage");
    assert!(log.ticks[120..]
        .iter()
        .all(|t| matches!(t.answer, Answer::Planned(_))));
    // Tracking continues: the planner's traces stay bounded after the outage.
    let last = log.ticks.last().unwrap();
    assert!(
        last.targets
            .iter()
            .all(|g| g.trace.is_finite() && g.trace < 1.0),
        "{:?}",
        last.targets
    );
    assert_eq!(log.timeouts, 20);
    assert_eq!(log.link_stats.faults.total().dropped, 20);
}

#[test]
fn in_an_outage_the_default_robots_retreat_by_the_law_and_end_it_farther_from_the_zone() {
    let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
    let config = s.config().unwrap();
    assert_eq!(
        config.limits.failsafe.mode,
        planner::model::FailsafeMode::Retreat
    );
    let o = opts(&s, 200, 0);
    let mut link = InProcLink::<f64>::with_faults("outage=100..120".parse().unwrap(), o.seed);
    let log = run(&s, &mut link, &o, &mut |_| {}).unwrap();
    let mean = config.comm_zones[0].mean;
    let mut retreated = vec![false; s.robots.len()];
    for k in 100..120 {
        let t = &log.ticks[k];
        assert_eq!(t.answer, Answer::NoReply, "tick {k}");
        for (i, r) in t.robots.iter().enumerate() {
            // The k-th tick without a command: the law, from the velocity applied before.
            let v = Vector2::from(log.ticks[k - 1].robots[i].applied);
            let want = planner::retreat::failsafe_velocity(&config, &r.position, &v, k as u32 - 99);
            assert!(
                (Vector2::from(r.applied) - want).norm() < 1e-12,
                "tick {k} robot {i}: {:?}, the law {want:?}",
                r.applied
            );
            retreated[i] |= r.applied != [0.0, 0.0];
        }
    }
    assert!(
        retreated.iter().any(|&r| r),
        "no robot was within a zone's reach"
    );
    // Braking first (within a_max) if it was flying toward the jammer, then away: every
    // robot that retreated ends the outage farther from the jammer's mean than it began it.
    for (i, _) in retreated.iter().enumerate().filter(|(_, &r)| r) {
        let d = |k: usize| (log.ticks[k].robots[i].position - mean).norm();
        assert!(
            d(120) > d(100),
            "robot {i}: {} m, then {} m",
            d(100),
            d(120)
        );
    }
}

#[test]
fn without_the_unlimited_option_an_outage_ends_the_run() {
    let s = fig3();
    let o = opts(&s, 200, 3);
    let mut link = InProcLink::<f64>::with_faults("outage=100..120".parse().unwrap(), o.seed);
    let e = run(&s, &mut link, &o, &mut |_| {}).unwrap_err();
    assert!(e.to_string().starts_with("tick 102: no answer"), "{e}");
}

#[test]
fn a_delay_within_the_timeout_is_waited_for_and_a_longer_one_is_not() {
    // A 1 s timeout for the 5 ms delays: the waiting is what is tested, and the shorter 50 ms
    // of the other tests was once missed on a loaded machine (a tick's solve plus 10 ms).
    let s = fig3();
    let o = RunOptions {
        timeout: Duration::from_secs(1),
        ..opts(&s, 10, 0)
    };
    let mut link = InProcLink::<f64>::with_faults("delay=5".parse().unwrap(), o.seed);
    let log = run(&s, &mut link, &o, &mut |_| {}).unwrap();
    assert!(log
        .ticks
        .iter()
        .all(|t| matches!(t.answer, Answer::Planned(_))));
    // Both ways delayed: the round trip is at least 10 ms.
    assert!(log.ticks.iter().all(|t| t.round_trip_us >= 10_000));
    assert_eq!(log.link_stats.faults.total().delayed, 20);

    let s = fig3();
    let o = RunOptions {
        timeout: Duration::from_millis(5),
        ..opts(&s, 10, 0)
    };
    let mut link = InProcLink::<f64>::with_faults("delay=20".parse().unwrap(), o.seed);
    let log = run(&s, &mut link, &o, &mut |_| {}).unwrap();
    assert!(log.ticks.iter().all(|t| t.answer == Answer::NoReply));
    assert!(log
        .ticks
        .iter()
        .all(|t| t.robots.iter().all(|r| r.applied == [0.0, 0.0])));
}

#[test]
fn duplicated_frames_are_answered_once_and_the_copies_dropped() {
    let (_, log, link) = faulty_run("dup=1", 20, 0);
    assert!(log
        .ticks
        .iter()
        .all(|t| matches!(t.answer, Answer::Planned(_))));
    // Every copy is a replay of a counter already seen: the planner's decoder drops the copies
    // of the host's frames, the host's the copies of the planner's, before they are answered
    // or looked at (protocol/SPEC.md §4.1).
    assert!(link.planner_decoder_stats().replayed > 0);
    assert!(log.link_stats.decoder.replayed > 0);
    assert_eq!(log.stale_replies, 0);
    // The planner planned each tick once, whatever the copies.
    assert_eq!(link.planner_replies().len(), 20);
}

/// An in-process link through which an attacker slips one TickInput into the line, at tick
/// `at`, with a sequence number `ahead` of the host's and a time far in the future; its answer
/// is swallowed. Every later real tick is then stale (or its time not increasing) for the
/// planner.
struct Forger {
    inner: InProcLink<f64>,
    at: u32,
    ahead: u32,
    last: Option<(u32, protocol::TickInput)>,
}

impl Link for Forger {
    fn kind(&self) -> LinkKind {
        self.inner.kind()
    }
    fn send(&mut self, seq: u32, msg: &Message) -> Result<(), LinkError> {
        if let Message::TickInput(t) = msg {
            self.last = Some((seq, t.clone()));
        }
        self.inner.send(seq, msg)
    }
    fn recv(&mut self, timeout: Duration) -> Result<(Header, Message), LinkError> {
        self.inner.recv(timeout)
    }
    fn stats(&self) -> LinkStats {
        self.inner.stats()
    }
    fn begin_tick(&mut self, tick: u32) {
        if tick == self.at {
            let (seq, mut forged) = self.last.clone().expect("a tick was sent");
            forged.time_ms = u32::MAX;
            self.inner
                .send(seq.wrapping_add(self.ahead), &Message::TickInput(forged))
                .unwrap();
            let answer = self.inner.recv(Duration::from_secs(1)).unwrap();
            assert!(
                matches!(answer.1, Message::TickOutput(_)),
                "the forgery was served"
            );
        }
        self.inner.begin_tick(tick);
    }
}

/// SPEC §3 and issue #14: one forged frame with a far-future seq and time used to lock the host
/// out until the end of the run (every later tick Nacked). The host now sets the session up
/// again after `RESYNC_AFTER` refused ticks, and the planner serves it again.
#[test]
fn a_planner_locked_out_by_one_frame_is_recovered_by_a_new_session() {
    use hil_sim::session::RESYNC_AFTER;
    let s = fig3();
    let o = opts(&s, 60, 0);
    let mut link = Forger {
        inner: InProcLink::<f64>::default(),
        at: 20,
        ahead: 1 << 30,
        last: None,
    };
    let log = run(&s, &mut link, &o, &mut |_| {}).unwrap();
    let refused: Vec<u32> = (0..60u32)
        .filter(|&k| matches!(log.ticks[k as usize].answer, Answer::Refused(_)))
        .collect();
    let last_refused = 20 + RESYNC_AFTER - 1;
    assert_eq!(refused, (20..=last_refused).collect::<Vec<_>>());
    assert_eq!(log.session_resyncs, 1);
    let resyncs: Vec<u32> = log
        .events
        .iter()
        .filter(|e| e.kind == EventKind::SessionResync)
        .map(|e| e.tick)
        .collect();
    assert_eq!(resyncs, vec![last_refused; s.robots.len()]);
    assert!(
        log.ticks[last_refused as usize + 1..]
            .iter()
            .all(|t| matches!(t.answer, Answer::Planned(_))),
        "served again after the new session"
    );
}
