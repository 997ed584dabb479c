//! Where a tick's Newton iterations go (docs/PERFORMANCE.md, "Where a warm tick's iterations
//! go"): runs a scenario with the firmware image under QEMU, replays the TickInputs it sent on
//! the host's f32 planner built as the image plans (the constraint screening as its HelloAck
//! says, the Config as the session sent it to the image's features), with the solver's step record (the planner's feature `trace`), and prints what each
//! tick's iterations did: the start (warm or cold, the blend toward rest, phase 1), the
//! iterations per barrier parameter μ, the step lengths and rejected trial points, the
//! cone-tip and damping events, and how many iterations ran after the commands had stopped
//! moving at the wire's 1 mm/s.
//!
//! ```text
//! cargo run --release -p system-tests --example solve_trace --features trace -- \
//!     [SCENARIO.toml] [--ticks N] [--detail ITERATIONS] [--f64]
//! ```
//!
//! Without a scenario file, the default scenario (fig3). The image is `$VIGIL_FIRMWARE_ELF`
//! or firmware/mcu's release build. `--detail K`: every step of the ticks with ≥ K iterations,
//! with the commands at each iterate. `--f64`: replay the same inputs on the host's f64
//! planner instead (the paper formulation's f64 ticks at the cap, docs/PERFORMANCE.md, "A pass
//! fewer per iteration"); its iterations are then compared with the f32 image's.

use std::collections::BTreeMap;
use std::time::Duration;

use hil_sim::link::serial::SerialLink;
use hil_sim::scenario::{Scenario, DEFAULT_SCENARIO};
use hil_sim::session::Exchange;
use hil_sim::session::{run, RunOptions};
use planner::kernel::Kernel;
use planner::solver::trace::{self, Event};
use planner::tick::{Planner, TickStatus};
use planner::wire::{parse_config, parse_tick};

/// Half the wire's 1 mm/s: commands this close to the answer are the answer on the wire.
const WIRE_HALF_STEP: f64 = 0.5e-3;

/// One Newton iteration of a tick.
#[derive(Default, Debug)]
struct Step {
    phase: u8,
    mu: f64,
    kkt: f64,
    damping: f64,
    /// The line search's trial points: α, accepted, strictly feasible.
    trials: Vec<(f64, bool, bool)>,
    /// The commands at the iterate.
    u: Vec<f64>,
    /// ‖u − u_end‖∞ at the iterate.
    dist: f64,
}

/// A group of ticks of the summary table, and which ticks it takes.
type Group<'a> = (&'a str, &'a dyn Fn(&TickTrace) -> bool);

/// What one tick's solve did.
#[derive(Default, Debug)]
struct TickTrace {
    warm: bool,
    blend: u8,
    min_g: f64,
    /// The warm start's repair ran (and left phase 1 out: `repaired_ok`).
    repaired: bool,
    repaired_ok: bool,
    worst: Option<planner::problem::ConstraintId>,
    iterations: u16,
    phase1: u16,
    /// Phase-2 iterations per μ (μ's bits, to group equal values).
    per_mu: BTreeMap<u64, u16>,
    /// Iterations whose accepted step was shorter than the first trial (backtracked).
    backtracked: u16,
    /// Rejected trial points.
    rejected: u16,
    /// Iterations whose accepted α < 1.
    short: u16,
    /// Iterations that entered the cone-tip chain.
    cone: u16,
    /// Iterations factorised from a damping τ > 0.
    damped: u16,
    /// Iterations after the commands stayed within half a wire step of the answer.
    after_settled: u16,
    /// Per iteration.
    steps: Vec<Step>,
    /// (stationarity, largest complementarity, ‖∇f‖∞) per iteration.
    parts: Vec<(f64, f64, f64)>,
}

fn analyse(events: &[Event]) -> TickTrace {
    let mut t = TickTrace::default();
    let mut iterates: Vec<[f64; 32]> = Vec::new();
    let mut n = 0usize;
    let mut end = [0.0; 32];
    for e in events {
        match *e {
            Event::Start { warm, .. } => {
                if t.steps.is_empty() {
                    t.warm = warm;
                }
            }
            Event::Blend {
                blend,
                min_g,
                worst,
            } if t.steps.is_empty() => {
                t.blend = blend;
                t.min_g = min_g;
                t.worst = worst;
            }
            Event::Iteration {
                phase,
                mu,
                kkt,
                stationarity,
                comp_max,
                grad_f,
                damping,
                u,
                n: nv,
            } => {
                n = nv as usize;
                if phase == 1 {
                    t.phase1 += 1;
                } else {
                    *t.per_mu.entry(mu.to_bits()).or_default() += 1;
                }
                if damping > 0.0 {
                    t.damped += 1;
                }
                iterates.push(u);
                t.steps.push(Step {
                    phase,
                    mu,
                    kkt,
                    damping,
                    u: u[..nv as usize].to_vec(),
                    ..Step::default()
                });
                t.parts.push((stationarity, comp_max, grad_f));
            }
            Event::ConeTip => t.cone += 1,
            Event::Trial {
                alpha,
                accepted,
                feasible,
            } => {
                if let Some(s) = t.steps.last_mut() {
                    s.trials.push((alpha, accepted, feasible));
                }
            }
            Event::End { u, .. } => end = u,
            Event::Blend { .. } => {}
            Event::Repair { min_g } => {
                t.repaired = true;
                t.repaired_ok = min_g >= 1e-4;
            }
        }
    }
    for s in &t.steps {
        let rejected =
            u16::try_from(s.trials.iter().filter(|(_, ok, _)| !ok).count()).unwrap_or(u16::MAX);
        t.rejected += rejected;
        if rejected > 0 {
            t.backtracked += 1;
        }
        if s.trials.iter().any(|&(a, ok, _)| ok && a < 1.0) {
            t.short += 1;
        }
    }
    // The distance of each iterate (before its step) to the answer; an iterate's step is
    // "after settled" if this and every later iterate are within half a wire step.
    let dist: Vec<f64> = iterates
        .iter()
        .map(|u| (0..n).map(|k| (u[k] - end[k]).abs()).fold(0.0, f64::max))
        .collect();
    for (s, d) in t.steps.iter_mut().zip(&dist) {
        s.dist = *d;
    }
    let mut settled = 0u16;
    for d in dist.iter().rev() {
        if *d <= WIRE_HALF_STEP {
            settled += 1;
        } else {
            break;
        }
    }
    t.after_settled = settled;
    t
}

/// The `pct` percentile of `sorted` (nearest rank).
fn percentile(sorted: &[u16], pct: usize) -> u16 {
    if sorted.is_empty() {
        return 0;
    }
    let i = (pct * sorted.len()).div_ceil(100).clamp(1, sorted.len()) - 1;
    sorted[i]
}

/// A tick's replay: its iterations and status.
type Replay = Box<dyn FnMut(&Exchange) -> (u16, &'static str)>;

/// The host's planner in `F` on the session's wire Config, planning as the image does (its
/// screening as its HelloAck says): a tick's replay gives its iterations and status.
fn host_planner<F: Kernel>(config: &protocol::Config, screening: bool) -> Replay {
    let mut host = Planner::<F>::new(parse_config::<F>(config).unwrap()).unwrap();
    host.without_screening = !screening;
    Box::new(move |x: &Exchange| {
        let out = host.tick(&parse_tick::<F>(x.seq, &x.input)).unwrap();
        let status = match out.status {
            TickStatus::Planned(s) => s.as_str(),
            _ => "not planned",
        };
        (out.iterations, status)
    })
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut path = None;
    let mut ticks = None;
    let mut detail = u16::MAX;
    let mut double = false;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--ticks" => ticks = args.next().and_then(|v| v.parse().ok()),
            "--detail" => detail = args.next().and_then(|v| v.parse().ok()).unwrap_or(30),
            "--f64" => double = true,
            _ => path = Some(a),
        }
    }
    let s = match &path {
        Some(p) => Scenario::from_toml(&std::fs::read_to_string(p).expect("read the scenario"))
            .expect("a valid scenario"),
        None => Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap(),
    };
    let opts = RunOptions {
        ticks: ticks.unwrap_or(s.ticks),
        timeout: Duration::from_secs(5),
        // The Config as the image plans it (its HelloAck's features): replayed as sent.
        allow_missing_features: true,
        ..RunOptions::for_scenario(&s)
    };
    let elf = qemu_link::build_firmware().expect("the firmware image");
    let mut link = SerialLink::boot_qemu(&elf).expect("boot QEMU");
    let log = run(&s, &mut link, &opts, &mut |_| {}).expect("the QEMU run");

    let screening = log.planner_features.screening;
    let mut replay: Replay = if double {
        host_planner::<f64>(&log.wire_config, screening)
    } else {
        host_planner::<f32>(&log.wire_config, screening)
    };
    let _ = trace::take();
    let mut traces: Vec<(TickTrace, &str)> = Vec::new();
    let (mut same_iterations, mut same_status) = (0, 0);
    for (k, x) in log.exchanges.iter().enumerate() {
        let (iterations, status) = replay(x);
        let events = trace::take();
        // An Infeasible tick may solve again (planner::infeasible): its rounds' iterations
        // are the tick's too; the start is the first solve's.
        let mut t = analyse(&events);
        t.iterations = iterations;
        let fw = x.output.as_ref().expect("a TickOutput");
        if fw.telemetry.iterations == iterations {
            same_iterations += 1;
        }
        if format!("{:?}", fw.telemetry.status) == status {
            same_status += 1;
        }
        if t.iterations >= detail {
            println!(
                "tick {k}: {} iterations ({status}), {} start, blend {} (min g {:.2e} at {:?}), phase 1 {}",
                t.iterations,
                if t.warm { "warm" } else { "cold" },
                t.blend,
                t.min_g,
                t.worst,
                t.phase1
            );
            for (i, (step, (st, cm, gf))) in t.steps.iter().zip(&t.parts).enumerate() {
                let Step {
                    phase: ph,
                    mu,
                    kkt,
                    damping: damp,
                    trials,
                    dist: d,
                    u,
                } = step;
                let u: Vec<String> = u.iter().map(|v| format!("{v:.6}")).collect();
                println!("      u [{}]", u.join(", "));
                let tr: Vec<String> = trials
                    .iter()
                    .map(|(a, ok, feasible)| {
                        // x: failed Armijo; i: not strictly feasible.
                        let mark = match (ok, feasible) {
                            (true, _) => "",
                            (false, true) => "x",
                            (false, false) => "i",
                        };
                        format!("{a:.3}{mark}")
                    })
                    .collect();
                println!(
                    "  {i:2} ph{ph} mu {mu:.1e} kkt {kkt:.1e} (stat {st:.1e} comp {cm:.1e} |gf| {gf:.1e}) damp {damp:.1e} |u-u*| {d:.1e} trials {}",
                    tr.join(" ")
                );
            }
        }
        traces.push((t, status));
    }

    let n = traces.len();
    println!(
        "{} ticks replayed; iterations equal to the firmware's on {same_iterations}, status on {same_status}",
        n
    );
    // The image's own cost (its telemetry: SysTick counts, × 40 instructions under
    // `-icount shift=0`) against its own iterations: a tick's fixed part and the part per
    // iteration, by least squares.
    let points: Vec<(f64, f64)> = log
        .ticks
        .iter()
        .filter(|t| t.iterations > 0)
        .map(|t| (f64::from(t.iterations), 40.0 * f64::from(t.cost)))
        .collect();
    if points.len() > 1 {
        let k = points.len() as f64;
        let (mx, my) = points
            .iter()
            .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / k, b + y / k));
        let sxy: f64 = points.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = points.iter().map(|(x, _)| (x - mx) * (x - mx)).sum();
        let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        println!(
            "the image's instructions per tick ≈ {:.0} + {:.0} × iterations (least squares over {} ticks; mean {:.1} iterations, {:.0} instructions)",
            my - slope * mx,
            slope,
            points.len(),
            mx,
            my
        );
    }
    let mut its: Vec<u16> = traces.iter().map(|(t, _)| t.iterations).collect();
    its.sort_unstable();
    let capped = traces
        .iter()
        .filter(|(_, s)| *s == "IterationLimit")
        .count();
    println!(
        "iterations p50 {} p90 {} p99 {} max {}; at the cap: {capped}",
        percentile(&its, 50),
        percentile(&its, 90),
        percentile(&its, 99),
        its[n - 1]
    );
    let mut statuses = BTreeMap::<&str, u32>::new();
    for (_, s) in &traces {
        *statuses.entry(s).or_default() += 1;
    }
    println!("statuses {statuses:?}");
    let mut why = BTreeMap::<String, (u32, f64)>::new();
    for (t, _) in &traces {
        if t.phase1 > 0 {
            let name = format!("{:?}", t.worst);
            let name = name.trim_start_matches("Some(");
            let kind = name.split([' ', '{', ')']).next().unwrap_or("").to_string();
            let e = why.entry(kind).or_default();
            e.0 += 1;
            e.1 = e.1.min(t.min_g);
        }
    }
    println!("phase 1 ticks by the constraint smallest at the last blend (count, most negative): {why:?}");
    let groups: [Group; 5] = [
        ("warm, taken as it is", &|t| {
            t.warm && t.blend == 0 && !t.repaired && t.phase1 == 0
        }),
        ("warm, blended toward rest", &|t| {
            t.warm && t.blend > 0 && !t.repaired && t.phase1 == 0
        }),
        ("warm, repaired", &|t| t.repaired_ok && t.phase1 == 0),
        ("cold, no phase 1", &|t| !t.warm && t.phase1 == 0),
        ("phase 1 (any start)", &|t| t.phase1 > 0),
    ];
    println!(
        "| start | ticks | iterations p50 / max | phase 1 | per μ (phase 2, mean) | α < 1 | backtracked (rejected trials) | cone tip | damped | after settled at 1 mm/s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, pick) in groups {
        let sel: Vec<&TickTrace> = traces.iter().map(|(t, _)| t).filter(|t| pick(t)).collect();
        if sel.is_empty() {
            println!("| {name} | 0 | | | | | | | | |");
            continue;
        }
        let m = sel.len() as f64;
        let mean =
            |f: &dyn Fn(&TickTrace) -> u16| sel.iter().map(|t| f64::from(f(t))).sum::<f64>() / m;
        let mut it: Vec<u16> = sel.iter().map(|t| t.iterations).collect();
        it.sort_unstable();
        let mut mus = BTreeMap::<u64, u32>::new();
        for t in &sel {
            for (mu, c) in &t.per_mu {
                *mus.entry(*mu).or_default() += u32::from(*c);
            }
        }
        let mut mu_list: Vec<(f64, u32)> =
            mus.iter().map(|(b, c)| (f64::from_bits(*b), *c)).collect();
        mu_list.sort_by(|a, b| b.0.total_cmp(&a.0));
        let per_mu: Vec<String> = mu_list
            .iter()
            .filter(|(_, c)| f64::from(*c) / m >= 0.05)
            .map(|(mu, c)| format!("{mu:.1e}: {:.1}", f64::from(*c) / m))
            .collect();
        println!(
            "| {name} | {} | {} / {} | {:.1} | {} | {:.1} | {:.1} ({:.1}) | {:.2} | {:.1} | {:.1} |",
            sel.len(),
            percentile(&it, 50),
            it[it.len() - 1],
            mean(&|t| t.phase1),
            per_mu.join(", "),
            mean(&|t| t.short),
            mean(&|t| t.backtracked),
            mean(&|t| t.rejected),
            mean(&|t| t.cone),
            mean(&|t| t.damped),
            mean(&|t| t.after_settled),
        );
    }
}
