#!/usr/bin/env python3
"""The least tracking error any planner can reach while it keeps the standoff (issue #12).

An oracle places every robot of a target at the smallest distance d the standoff's chance
constraint allows, measured from the *true* target, takes a range–bearing measurement from
each robot at every tick (no zone, no jam, no minimum range), and filters with the exact
linear-Gaussian model. Its steady-state covariance is the posterior Cramér–Rao bound of that
geometry (the measurement model of planner::measurement, the constant-velocity motion of
planner::ekf), so no estimator, and no planner whose robots are at least d away, has a lower
mean squared error. Two relaxations make it a bound rather than an estimate:

- **isotropic**: each robot's information per tick is taken as λ_max·I, the largest
  eigenvalue of `I_r(d)·r rᵀ + I_b(d)/d²·t tᵀ` in every direction (the robot's geometry is
  free, as if it saw the target from everywhere at once); the `geometric` row keeps the true
  information matrix of robots at their best fixed relative bearing;
- **the least margin**: the chance constraint P(‖y − x‖ ≤ d_s) ≤ ε_s on an isotropic Gaussian
  estimate x ~ N(x̂, σ²I) holds only if ‖y − x̂‖ ≥ D(σ), where P(‖y − x‖ ≤ d_s) = ε_s at
  ‖y − x̂‖ = D (the non-central χ² with 2 degrees of freedom); σ² is the oracle's own
  predicted variance, the smallest of its two axes. The least fixed point of d = D(σ(d)),
  found by iterating from d = d_s, is the bound's distance (σ grows with d, D with σ).

  R⁻¹(d) = diag(range_peak·e^(−range_shape·d), bearing_peak·e^(−bearing_shape·d)),
  position information along the line of sight I_r(d), across it I_b(d)/d²;
  P⁻ = F P Fᵀ + q·I,  P = (P⁻⁻¹ + Hᵀ J H)⁻¹   (per axis, state (p, v), dt the tick).

Usage: python3 tools/tracking_bound/bound.py scenarios/fig3.toml [--standoff 0.5] [--eps 0.05]
(robots per target: the scenario's robots over its targets). Prints the bound's distance, its
mean trace and its RMSE, √(trace).
"""
import argparse
import math
import tomllib

import numpy as np
from scipy.stats import ncx2

# planner::model::defaults (SENSOR_PEAK, SENSOR_SHAPE), used where the scenario omits them.
DEFAULT_PEAK, DEFAULT_SHAPE = 15.0, 0.2


def steady_state(info_per_axis, q, dt):
    """Posterior and predicted position variance of one axis at steady state."""
    f = np.array([[1.0, dt], [0.0, 1.0]])
    p = np.eye(2)
    prev = None
    for _ in range(100_000):
        pred = f @ p @ f.T + q * np.eye(2)
        p = np.linalg.inv(np.linalg.inv(pred) + np.diag([info_per_axis, 0.0]))
        if prev is not None and abs(p[0, 0] - prev) < 1e-15:
            break
        prev = p[0, 0]
    return p[0, 0], pred[0, 0]


def information(d, sensor):
    """Position information per tick of one robot at distance d: (along, across) the line."""
    along = sensor["range_peak"] * math.exp(-sensor["range_shape"] * d)
    across = sensor["bearing_peak"] * math.exp(-sensor["bearing_shape"] * d) / (d * d)
    return along, across


def least_distance(d_s, eps, sigma2):
    """The least D with P(‖y − x‖ ≤ d_s) ≤ eps for x ~ N(x̂, σ²I), ‖y − x̂‖ = D."""
    lo, hi = d_s, d_s + 20.0 * math.sqrt(sigma2) + 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if ncx2.cdf(d_s * d_s / sigma2, 2, mid * mid / sigma2) > eps:
            lo = mid
        else:
            hi = mid
    return hi


def trace_at(d, robots_per_target, sensor, q, dt, isotropic):
    along, across = information(d, sensor)
    m = robots_per_target
    if isotropic:
        post, pred = steady_state(m * max(along, across), q, dt)
        return 2.0 * post, pred
    # Best fixed geometry: robots split between two orthogonal lines of sight, or all on one.
    best = None
    for on_x in range(0, m + 1):
        on_y = m - on_x
        ix = on_x * along + on_y * across
        iy = on_y * along + on_x * across
        px, qx = steady_state(ix, q, dt)
        py, qy = steady_state(iy, q, dt)
        cand = (px + py, min(qx, qy))
        if best is None or cand[0] < best[0]:
            best = cand
    return best


def bound(d_s, eps, robots_per_target, sensor, q, dt, isotropic):
    d = d_s
    for _ in range(500):
        tr, pred = trace_at(d, robots_per_target, sensor, q, dt, isotropic)
        nd = least_distance(d_s, eps, pred) if eps is not None else d_s
        if abs(nd - d) < 1e-9:
            break
        d = nd
    tr, _ = trace_at(d, robots_per_target, sensor, q, dt, isotropic)
    return d, tr


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("--standoff", type=float, help="d_s (m); default the scenario's, else 0.5")
    ap.add_argument("--eps", type=float, help="ε_s; default the scenario's, else 0.05")
    args = ap.parse_args()
    with open(args.scenario, "rb") as fh:
        sc = tomllib.load(fh)
    s = sc.get("sensor", {})
    sensor = {
        "range_peak": s.get("range_peak", DEFAULT_PEAK),
        "range_shape": s.get("range_shape", DEFAULT_SHAPE),
        "bearing_peak": s.get("bearing_peak", DEFAULT_PEAK),
        "bearing_shape": s.get("bearing_shape", DEFAULT_SHAPE),
    }
    limits = sc.get("limits", {})
    d_s = args.standoff if args.standoff is not None else limits.get("standoff", 0.5)
    eps = args.eps if args.eps is not None else limits.get("standoff_eps", 0.05)
    m = len(sc["robots"]) / len(sc["targets"])
    if m != int(m):
        raise SystemExit(f"{len(sc['robots'])} robots over {len(sc['targets'])} targets: not whole")
    q, dt = sc["process_noise"], sc["dt"]
    print(f"{sc['name']}: d_s {d_s} m, eps_s {eps}, {int(m)} robot(s) per target, q {q}, dt {dt}")
    for label, iso in (("isotropic (the bound)", True), ("geometric", False)):
        for margin in (True, False):
            d, tr = bound(d_s, eps if margin else None, int(m), sensor, q, dt, iso)
            what = "with the chance margin" if margin else "at d_s, no margin"
            print(f"  {label:22s} {what:23s} d {d:.3f} m  trace {tr:.4f} m²  RMSE {math.sqrt(tr):.3f} m")


if __name__ == "__main__":
    main()
