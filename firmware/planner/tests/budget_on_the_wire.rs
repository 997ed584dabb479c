//! The work budget end to end through the planner's server: a board too slow for a
//! full-capacity cold tick answers it with the wire status `BudgetExhausted` and commands
//! within the bounds, having used no more than its budget; at the reference rate the same
//! tick converges.
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: a handful of chunk indices; the f64 speed bound rounded to the wire's f32"
)]

use planner::model::Config;
use planner::serve::{NoClock, Server};
use planner::solver::WorkBudget;
use planner::wire::emit_config;
use planner::Kernel;
use protocol::units::mps_from_mm_s;
use protocol::{ConfigSplitter, Header, Message, Status, PROTOCOL_VERSION};
use vigil_test_support::scenario::{mission, wire_input, Size};

fn header(msg: &Message, seq: u32) -> Header {
    Header {
        version: PROTOCOL_VERSION,
        kind: msg.kind(),
        seq,
    }
}

/// The first (cold) full-capacity tick on a server whose board executes `rate` instructions
/// per second: its wire status, and the units used against the budget.
fn first_tick<F: Kernel>(rate: u32) -> (Status, u32, u32) {
    let (cfg, robots, circles): (Config<f64>, _, _) = mission(Size(16, 8, 4, 4), 1);
    let mut server = Server::<F>::new();
    server.set_instruction_rate(rate);
    let wire = emit_config(&cfg).unwrap();
    let mut answer = None;
    for (seq, part) in ConfigSplitter::new(&wire).unwrap().enumerate() {
        answer = server.handle(&header(&part, seq as u32), &part, &mut NoClock);
    }
    assert!(matches!(answer, Some(Message::ConfigAck(_))), "{answer:?}");
    let msg = Message::TickInput(wire_input(0, cfg.dt, &robots, &circles));
    let Some(Message::TickOutput(out)) = server.handle(&header(&msg, 100), &msg, &mut NoClock)
    else {
        panic!("no TickOutput")
    };
    let v_max = cfg.limits.speed.per_axis() as f32;
    for c in &out.commands {
        for v in c.vel_mm_s.map(mps_from_mm_s) {
            assert!(v.is_finite() && v.abs() <= v_max, "{v} m/s");
        }
    }
    let planner = server.planner().unwrap();
    (
        out.telemetry.status,
        planner.stats().last_work,
        planner.tick_budget().units,
    )
}

#[test]
fn a_slow_board_answers_budget_exhausted_within_its_budget() {
    for (name, slow, reference) in [
        (
            "f32",
            first_tick::<f32>(1),
            first_tick::<f32>(planner::solver::REFERENCE_INSTRUCTIONS_PER_S),
        ),
        (
            "f64",
            first_tick::<f64>(1),
            first_tick::<f64>(planner::solver::REFERENCE_INSTRUCTIONS_PER_S),
        ),
    ] {
        let (status, work, budget) = slow;
        assert_eq!(budget, WorkBudget::MIN_UNITS, "{name}: the smallest budget");
        assert_eq!(status, Status::BudgetExhausted, "{name}");
        assert!(work <= budget, "{name}: {work} units of {budget}");
        let (status, work, budget) = reference;
        assert_eq!(
            status,
            Status::Solved,
            "{name}: at 168 MHz the tick converges"
        );
        assert!(
            work <= budget && work > WorkBudget::MIN_UNITS,
            "{name}: {work} of {budget}"
        );
    }
}
