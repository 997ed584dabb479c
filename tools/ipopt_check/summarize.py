#!/usr/bin/env python3
"""Summarise one or more results.jsonl files written by check.py (markdown to stdout)."""
import collections
import json
import sys

import numpy as np


def pct(a, q):
    return float(np.percentile(a, q)) if len(a) else float("nan")


def summarize(path):
    recs = [json.loads(l) for l in open(path)]
    n = len(recs)
    status = collections.Counter(r["status"] for r in recs)
    solved = [r for r in recs if r["status"] == "Solved"]
    cls_all = collections.Counter(r["class"] for r in recs)
    cls_solved = collections.Counter(r["class"] for r in solved)
    rel = np.array([abs(r["rel"]) for r in solved if r["rel"] is not None])
    signed = np.array([r["rel"] for r in solved if r["rel"] is not None])
    matched = sum(1 for r in solved if r["class"] == "match")
    print(f"### `{path}`\n")
    print(f"- instances: {n}; robots {min(r['m'] for r in recs)}–{max(r['m'] for r in recs)}, "
          f"constraints per instance {min(r['ng'] for r in recs)}–{max(r['ng'] for r in recs)}")
    print(f"- host status: " + ", ".join(f"{k} {v}" for k, v in sorted(status.items())))
    print(f"- Solved and matching IPOPT's best local optimum to 1e-6 relative objective, with "
          f"constraints/objective agreeing: **{matched} / {len(solved)}**")
    print(f"- classes (Solved only): " + ", ".join(f"{k} {v}" for k, v in sorted(cls_solved.items())))
    print(f"- classes (all): " + ", ".join(f"{k} {v}" for k, v in sorted(cls_all.items())))
    if len(rel):
        print(f"- |rel objective diff| (Solved, ours − IPOPT best)/|IPOPT best|: p50 {pct(rel, 50):.2e}, "
              f"p90 {pct(rel, 90):.2e}, p99 {pct(rel, 99):.2e}, max {rel.max():.2e}; "
              f"ours lower than IPOPT in {int((signed < 0).sum())} (min signed {signed.min():.2e})")
    r0 = [(r["f_ours"] - r["ip0"]["f"]) / abs(r["ip0"]["f"]) for r in solved
          if r["ip0"]["success"] and r["ip0"]["viol"] <= 1e-8]
    r0 = np.array(r0)
    print(f"- ours vs IPOPT from the start alone (both start at u = 0, or the rest command; "
          f"{len(r0)} Solved with a good IPOPT-from-the-start run): ours higher by > 1e-6 rel in {int((r0 > 1e-6).sum())}, lower by "
          f"> 1e-6 rel in {int((r0 < -1e-6).sum())}, equal within 1e-6 in "
          f"{int((abs(r0) <= 1e-6).sum())}")
    ce = np.array([r["con_max_abs_diff"] for r in recs if "con_max_abs_diff" in r])
    oe = np.array([r["obj_eval_rel"] for r in recs if "obj_eval_rel" in r])
    te = np.array([r["trace_eval_abs"] for r in recs if "trace_eval_abs" in r])
    mg = np.array([r["min_g_ours"] for r in recs if r.get("min_g_ours") is not None])
    print(f"- reported constraint values vs independent formula, max abs diff: "
          f"p50 {pct(ce, 50):.1e}, max {ce.max():.1e}; constraint sets identical and in README "
          f"order in {sum(1 for r in recs if r.get('con_order_same'))} / {n}")
    print(f"- reported objective vs independent formula, max rel diff {oe.max():.1e}; "
          f"traces max abs diff {te.max():.1e}")
    print(f"- min constraint value at our commands (independent formula): {mg.min():.3e}; "
          f"max box violation {max(r.get('box_viol_ours', 0) for r in recs):.1e}")
    act = np.array([r["ip0"]["n_active"] for r in recs if "ip0" in r])
    print(f"- nonlinear constraints active (< 1e-6) at IPOPT-from-the-start solution: "
          f"{int((act > 0).sum())} / {n} instances have ≥ 1 (max {act.max()})")
    ip0 = collections.Counter(r["ip0"]["status"] for r in recs if "ip0" in r)
    ipw = collections.Counter(r["ipw"]["status"] for r in recs if "ipw" in r)
    print(f"- IPOPT from the start (u = 0, or the rest command under an acceleration bound): " + ", ".join(f"{k} {v}" for k, v in sorted(ip0.items())))
    print(f"- IPOPT from ours: " + ", ".join(f"{k} {v}" for k, v in sorted(ipw.items())))
    v0 = collections.Counter(r["ip0"].get("variant", 0) for r in recs if "ip0" in r)
    vw = collections.Counter(r["ipw"].get("variant", 0) for r in recs if "ipw" in r)
    print(f"- IPOPT option set that succeeded (0 = bound_relax_factor 0, 1 = default 1e-8 "
          f"relaxation, 2 = adaptive μ): from 0 {dict(sorted(v0.items()))}, from ours "
          f"{dict(sorted(vw.items()))}")
    t_ours = np.array([r["t_ours_us"] for r in recs if "t_ours_us" in r]) * 1e-6
    t_ip0 = np.array([r["ip0"]["t_ipopt_s"] for r in recs if "ip0" in r])
    t_ipw = np.array([r["ipw"]["t_ipopt_s"] for r in recs if "ipw" in r])
    it_ours = np.array([r["iters"] for r in recs if "iters" in r])
    it_ip0 = np.array([r["ip0"]["iters"] for r in recs if "ip0" in r])
    print(f"- time per solve, p50 / p99 / max: ours (solve_time_us) {pct(t_ours,50)*1e3:.2f} / "
          f"{pct(t_ours,99)*1e3:.2f} / {t_ours.max()*1e3:.2f} ms; IPOPT from 0 (t_wall_total, "
          f"incl. CasADi AD evaluation) {pct(t_ip0,50)*1e3:.1f} / {pct(t_ip0,99)*1e3:.1f} / "
          f"{t_ip0.max()*1e3:.1f} ms; IPOPT from ours {pct(t_ipw,50)*1e3:.1f} / "
          f"{pct(t_ipw,99)*1e3:.1f} / {t_ipw.max()*1e3:.1f} ms")
    print(f"- iterations p50 / max: ours {int(pct(it_ours,50))} / {it_ours.max()}; IPOPT from 0 "
          f"{int(pct(it_ip0,50))} / {it_ip0.max()}")
    print(f"- iterations mean / sum: ours {it_ours.mean():.1f} / {it_ours.sum()}; IPOPT from the "
          f"start {it_ip0.mean():.1f} / {it_ip0.sum()}; ours > 2x IPOPT-from-the-start in "
          f"{int((it_ours > 2 * it_ip0).sum())} / {len(it_ours)}")
    lims = [r.get("limits") for r in recs if r.get("limits")]
    if any(r.get("formulation") == "flyable" for r in recs):
        mix = collections.Counter(
            (l["bound"], "accel" if l["accel"] is not None else "-",
             "standoff" if l["standoff"] is not None else "-") for l in lims)
        print("- limits (speed bound, accel, standoff): "
              + ", ".join(f"{'/'.join(k)} {v}" for k, v in sorted(mix.items())))
        by = collections.defaultdict(list)
        for r in recs:
            if "iters" in r and r.get("limits"):
                by[r["limits"]["bound"]].append((r["iters"], r["ip0"]["iters"]))
        for k, v in sorted(by.items()):
            a = np.array(v)
            print(f"- iterations with the {k} speed bound ({len(a)}): ours p50 {int(pct(a[:, 0], 50))}, "
                  f"mean {a[:, 0].mean():.1f}, max {a[:, 0].max()}; IPOPT from the start p50 "
                  f"{int(pct(a[:, 1], 50))}, mean {a[:, 1].mean():.1f}, max {a[:, 1].max()}")
    kinds = collections.Counter()
    kinds_m = collections.Counter()
    for r in recs:
        for k, c in r.get("active", {}).items():
            kinds[k] += 1
            kinds_m[k] += r["class"] == "match"
    if kinds:
        print("- constraint kinds active (< 1e-6) at IPOPT's best point, instances (of which "
              "match): " + ", ".join(f"{k} {kinds[k]} ({kinds_m[k]})" for k in sorted(kinds)))
    bad = [r for r in recs if r["class"] != "match" or r["status"] != "Solved"]
    if bad:
        print("\n| # | robots | status | iters | kkt | f ours | f IPOPT0 | f IPOPT-from-ours | "
              "dist ours→IPOPT-from-ours | local probe: min rel Δf, 300 random perturbations; robots with ‖u‖<1e-3 | rel | class |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in bad:
            ip0, ipw = r.get("ip0", {}), r.get("ipw", {})
            rel = f"{r['rel']:.2e}" if r.get("rel") is not None else "-"
            pr = r.get("probe")
            prs = (f"{pr['min_rel_change']:.1e}; {pr['robots_still']}/{pr['robots']} still" if pr and "robots_still" in pr else "-")
            print(f"| {r['index']} | {r['m']} | {r['status']} | {r.get('iters')} | "
                  f"{r.get('kkt', 0):.1e} | {r.get('f_ours', float('nan')):.10g} | "
                  f"{ip0.get('f', float('nan')):.10g} ({ip0.get('status')}) | "
                  f"{ipw.get('f', float('nan')):.10g} ({ipw.get('status')}) | "
                  f"{r.get('ipw_dist', float('nan')):.1e} | {prs} | {rel} | {r['class']} |")
    print()


if __name__ == "__main__":
    for p in sys.argv[1:]:
        summarize(p)
