#!/usr/bin/env python3
"""Runs a scenario on many seeds with the f32 firmware under QEMU (`vigil hil --qemu`), one
QEMU boot per seed, and pools each run's summary.json: the run-level risk (issue #13), the
exact risk at Solved ticks, the mean trace and the instruction counts per tick.

    python3 tools/qemu_seeds/run.py --scenario fig3 --seeds 0..50 [--jobs 2] [--out DIR]
        [--elf FILE] [--allow-missing-features]

The scenario is a built-in name or a TOML file, as `vigil hil --scenario` takes. The shipped
image has the zone belief and lacks the rescue: a scenario asking for `jammed = "rescue"` or
`parked = "pull"` (or an image built without the belief, `--elf`, with a scenario asking for
`belief = "posterior"`) is refused on every seed without `--allow-missing-features` (the runs
then plan without it, and pooled.json's `planned_without` says so). Needs
target/release/vigil (`cargo build --release`) and qemu-system-arm. Prints a
Markdown table row and writes DIR/pooled.json.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor


def run_seed(vigil, scenario, seed, out, extra):
    folder = os.path.join(out, f"seed-{seed}")
    cmd = [vigil, "hil", "--qemu", "--scenario", scenario, "--seed", str(seed), "--out", folder,
           "--force", "--no-plots", "--no-mcap"] + extra
    done = subprocess.run(cmd, capture_output=True, text=True)
    path = os.path.join(folder, "summary.json")
    if done.returncode != 0 or not os.path.exists(path):
        sys.exit(f"seed {seed}: `{' '.join(cmd)}` exited {done.returncode}\n{done.stderr[-2000:]}")
    with open(path) as f:
        return json.load(f)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="fig3")
    ap.add_argument("--seeds", default="0..20", help="FIRST..END (END excluded)")
    ap.add_argument("--out", default="target/qemu_seeds")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--vigil", default="target/release/vigil")
    ap.add_argument("--elf", help="the QEMU image (default: vigil's)")
    ap.add_argument("--allow-missing-features", action="store_true",
                    help="run a scenario that asks for a planner feature the image lacks, as the "
                         "image plans it (vigil hil --allow-missing-features; summary.json "
                         "planned_without)")
    args = ap.parse_args()
    first, end = (int(v) for v in args.seeds.split(".."))
    extra = ["--elf", args.elf] if args.elf else []
    if args.allow_missing_features:
        extra.append("--allow-missing-features")
    os.makedirs(args.out, exist_ok=True)
    with ThreadPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(lambda s: run_seed(args.vigil, args.scenario, s, args.out, extra),
                             range(first, end)))
    risk = [r["run_risk"] for r in runs]
    with_next = sum(r["jammed_with_next"] for r in risk)
    next_too = sum(r["jammed_next_too"] for r in risk)
    ratios = [z["max_solved"] / z["bound"] for r in runs for kind in ("sensing", "comm")
              for z in r["exact_risk"][kind] if z.get("max_solved") is not None]
    p50 = [r["instructions_p50"] for r in runs if r.get("instructions_p50") is not None]
    mx = [r["instructions_max"] for r in runs if r.get("instructions_max") is not None]
    without = sorted({m["field"] for r in runs for m in r.get("planned_without", [])})
    pooled = {
        "scenario": args.scenario,
        "planned_without": without,
        "seeds": [first, end],
        "mean_trace": statistics.fmean(r["mean_trace"] for r in runs),
        "jammed_share": statistics.fmean(r["jammed_share"] for r in risk),
        "ticks_any_jammed_share": statistics.fmean(r["ticks_any_jammed_share"] for r in risk),
        "jammed_again": next_too / with_next if with_next else None,
        "longest_jammed_spell": max(r["longest_jammed_spell"] for r in risk),
        "runs_with_a_spell_over_30": sum(1 for r in risk if r["long_jammed_spells"] > 0),
        "stuck_events": sum(r["stuck_events"] for r in risk),
        "max_exact_risk_over_bound_solved": max(ratios) if ratios else None,
        "instructions_p50_median": statistics.median(p50) if p50 else None,
        "instructions_max_max": max(mx) if mx else None,
    }
    with open(os.path.join(args.out, "pooled.json"), "w") as f:
        json.dump(pooled, f, indent=1)
    fmt = lambda v, spec: "–" if v is None else format(v, spec)
    print("| scenario | seeds | mean trace (m²) | jammed robot-ticks | ticks with a robot jammed "
          "| P(jammed again) | longest spell | runs with a spell > 30 | stuck events "
          "| max exact risk / bound (Solved) | instructions p50 (median run) | instructions max |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    print(f"| {args.scenario} | {first}–{end - 1} | {pooled['mean_trace']:.4f} "
          f"| {100 * pooled['jammed_share']:.2f} % | {100 * pooled['ticks_any_jammed_share']:.2f} % "
          f"| {fmt(pooled['jammed_again'], '.3f')} | {pooled['longest_jammed_spell']} "
          f"| {pooled['runs_with_a_spell_over_30']} | {pooled['stuck_events']} "
          f"| {fmt(pooled['max_exact_risk_over_bound_solved'], '.3f')} "
          f"| {fmt(pooled['instructions_p50_median'], '.0f')} | {fmt(pooled['instructions_max_max'], '.0f')} |")


if __name__ == "__main__":
    main()
