"""CI gate on a check.py run: no constraint/objective disagreement, every instance Solved, and
at least 90 % matching IPOPT's best local optimum (RESULTS.md: 894 of 900).

    python3 tools/ipopt_check/ci_gate.py RESULTS.jsonl [--require-active KIND ...]

`--require-active KIND ...` also fails unless each listed constraint kind (`sensing`,
`standoff`, `speed`, `accel`, `comm`, `separation`, or `box` for the command box) is active
(value < 1e-6, check.py's ACTIVE_TOL) at IPOPT's best point in at least one instance that
matches, so that the run is known to have tested it.
"""
import argparse
import collections
import json
import sys

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("results")
ap.add_argument("--require-active", nargs="+", default=[], metavar="KIND")
args = ap.parse_args()

recs = [json.loads(line) for line in open(args.results)]
n = len(recs)
solved = sum(r["status"] == "Solved" for r in recs)
match = sum(r["class"] == "match" for r in recs)
disagree = [r["file"] for r in recs if r["class"] in ("constraint/objective disagreement",)]
print(f"ipopt_check: {n} instances, {solved} Solved, {match} match IPOPT, {len(disagree)} disagree")
for r in recs:
    if r["status"] != "Solved" or r["class"] != "match":
        print(f"  {r['file']}: {r['status']}, {r['class']}, rel {r.get('rel')}")
ok = n > 0 and not disagree and solved == n and match >= 0.9 * n

active = collections.Counter()
for r in recs:
    if r["class"] == "match":
        for kind, count in r.get("active", {}).items():
            if count > 0:
                active[kind] += 1
if args.require_active:
    print("active at IPOPT's optimum, in matching instances: "
          + ", ".join(f"{k} {active[k]}" for k in args.require_active))
    missing = [k for k in args.require_active if active[k] == 0]
    if missing:
        print(f"ipopt_check: never active in a matching instance: {', '.join(missing)}")
        ok = False
sys.exit(0 if ok else 1)
