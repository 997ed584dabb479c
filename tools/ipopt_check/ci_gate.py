"""CI gate on a check.py run: no constraint/objective disagreement, every instance Solved, and
at least 90 % matching IPOPT's best local optimum (RESULTS.md: 894 of 900).

    python3 tools/ipopt_check/ci_gate.py RESULTS.jsonl
"""
import json
import sys

recs = [json.loads(line) for line in open(sys.argv[1])]
n = len(recs)
solved = sum(r["status"] == "Solved" for r in recs)
match = sum(r["class"] == "match" for r in recs)
disagree = [r["file"] for r in recs if r["class"] in ("constraint/objective disagreement",)]
print(f"ipopt_check: {n} instances, {solved} Solved, {match} match IPOPT, {len(disagree)} disagree")
ok = n > 0 and not disagree and solved == n and match >= 0.9 * n
sys.exit(0 if ok else 1)
