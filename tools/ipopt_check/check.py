#!/usr/bin/env python3
"""Cross-check `vigil solve` against IPOPT (CasADi) on random feasible instances.

The CasADi model below is written from README.md and the formulas in the planner's module
docs, not from the Rust code. See README.md in this directory.
"""
import argparse
import collections
import json
import math
import os
import subprocess
import sys
import time

import casadi as ca
import numpy as np
from scipy.special import erfinv

SIDE = 12.0  # positions in [0, SIDE]^2
MARGIN0 = 0.02  # every constraint at u = 0 must be >= this
REL_TOL = 1e-6  # objective agreement
CON_TOL = 1e-9  # constraint value agreement / feasibility
ACTIVE_TOL = 1e-6  # a constraint below this at IPOPT's best point is active
DEFAULT_SENSOR = dict(range_peak=15.0, range_shape=0.2, bearing_peak=15.0, bearing_shape=0.2)


# ----------------------------------------------------------------------------- generation
def rand_spd(rng, lo, hi):
    ev = 10 ** rng.uniform(math.log10(lo), math.log10(hi), size=2)
    th = rng.uniform(0, math.pi)
    r = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    c = r @ np.diag(ev) @ r.T
    c = 0.5 * (c + c.T)
    return [[float(c[0, 0]), float(c[0, 1])], [float(c[1, 0]), float(c[1, 1])]]


def zone_term(y, mean, cov, cz):
    """D - c*sigma for a zone, numpy (used only for generation)."""
    v = np.asarray(mean) - np.asarray(y)
    vv = v @ v
    return math.sqrt(vv) - cz * math.sqrt(v @ np.asarray(cov) @ v / vv)


def c_sense(eps):
    return math.sqrt(2.0) * float(erfinv(1.0 - 2.0 * eps))


def c_comm(eps):
    return math.sqrt(2.0) * float(erfinv(2.0 * eps - 1.0))


def robot_ok(x, i, pos, prob):
    """Are all constraints that involve robot i and robots < i satisfied by >= MARGIN0 at u=0?"""
    xi = np.asarray(x)
    for z in prob["sensing_zones"]:
        if zone_term(xi, z["mean"], z["cov"], c_sense(z["eps"])) - z["radius"] < MARGIN0:
            return False
    cr2 = prob["comm_range"] ** 2
    dmin = prob["min_separation"]
    for j in range(i):
        xj = np.asarray(pos[j])
        d2 = float((xi - xj) @ (xi - xj))
        if d2 - dmin * dmin < MARGIN0:
            return False
        if d2 <= cr2:
            d = math.sqrt(d2)
            for z in prob["comm_zones"]:
                cz = c_comm(z["eps"])
                # constraint of i w.r.t. neighbour j and of j w.r.t. neighbour i
                if zone_term(xi, z["mean"], z["cov"], cz) - z["delta"] * d < MARGIN0:
                    return False
                if zone_term(xj, z["mean"], z["cov"], cz) - z["delta"] * d < MARGIN0:
                    return False
    return True


def propose(rng, i, pos, prob):
    """A candidate position: uniform, or near a zone boundary / another robot (to make
    constraints active at the optimum)."""
    r = rng.uniform()
    zones = [("s", z) for z in prob["sensing_zones"]] + [("c", z) for z in prob["comm_zones"]]
    if r < 0.3 and zones:
        kind, z = zones[rng.integers(len(zones))]
        th = rng.uniform(0, 2 * math.pi)
        a = np.array([math.cos(th), math.sin(th)])
        sig = math.sqrt(a @ np.asarray(z["cov"]) @ a)
        if kind == "s":
            dist = z["radius"] + c_sense(z["eps"]) * sig + rng.uniform(MARGIN0, 0.4)
        else:
            dist = c_comm(z["eps"]) * sig + rng.uniform(MARGIN0, 3.0)
        return np.asarray(z["mean"]) - dist * a  # v = mean - y = dist * a
    if r < 0.5 and i > 0:
        j = rng.integers(i)
        th = rng.uniform(0, 2 * math.pi)
        dist = math.sqrt(prob["min_separation"] ** 2 + MARGIN0) + rng.uniform(0.0, 0.3)
        return np.asarray(pos[j]) + dist * np.array([math.cos(th), math.sin(th)])
    return rng.uniform(0, SIDE, size=2)


def base_problem(rng, wc_lo, wc_hi, max_robots=16):
    """Everything but the robots: (number of robots, the problem without them)."""
    m = int(rng.integers(2, max_robots + 1))
    nt = int(rng.integers(1, 9))
    ns = int(rng.integers(0, 5))
    nc = int(rng.integers(0, 5))
    prob = {
        "dt": 0.1,
        # The paper's formulation: a per-axis box of half-width `speed`, nothing else.
        "formulation": "paper",
        "limits": {"speed": float(rng.uniform(0.5, 2.0))},
        "w_trace": 1.0,
        "w_control": float(10 ** rng.uniform(math.log10(wc_lo), math.log10(wc_hi))),
        "control": "norm",
        "process_noise": float(rng.uniform(0.0, 0.05)),
        "targets": [
            {"mean": [float(v) for v in rng.uniform(0, SIDE, 2)], "cov": rand_spd(rng, 0.02, 2.0)}
            for _ in range(nt)
        ],
        "sensing_zones": [
            {
                "mean": [float(v) for v in rng.uniform(0, SIDE, 2)],
                "cov": rand_spd(rng, 0.01, 0.5),
                "radius": float(rng.uniform(0.3, 1.5)),
                "eps": float(rng.uniform(0.02, 0.45)),
            }
            for _ in range(ns)
        ],
        "comm_zones": [
            {
                "mean": [float(v) for v in rng.uniform(0, SIDE, 2)],
                "cov": rand_spd(rng, 0.01, 0.5),
                "delta": float(rng.uniform(0.2, 1.5)),
                "eps": float(rng.uniform(0.55, 0.98)),
            }
            for _ in range(nc)
        ],
        "comm_range": float(rng.uniform(2.0, 8.0)),
        "min_separation": float(rng.uniform(0.1, 0.5)),
    }
    return m, prob


def add_workspace(rng, prob, pts):
    """A workspace box around the points `pts`, tight enough to be active sometimes."""
    p = np.asarray(pts)
    lo = p.min(axis=0) - rng.uniform(0.005, 0.3, 2)
    hi = p.max(axis=0) + rng.uniform(0.005, 0.3, 2)
    prob["workspace"] = {"min": [float(v) for v in lo], "max": [float(v) for v in hi]}


def generate(rng, wc_lo, wc_hi, extras):
    while True:
        m, prob = base_problem(rng, wc_lo, wc_hi)
        if extras:
            if rng.uniform() < 0.25:
                prob["control"] = "squared"
        pos = []
        failed = False
        for i in range(m):
            for _ in range(400):
                x = propose(rng, i, pos, prob)
                if np.all(x >= 0) and np.all(x <= SIDE) and robot_ok(x, i, pos, prob):
                    pos.append([float(x[0]), float(x[1])])
                    break
            else:
                failed = True
                break
        if failed:
            continue
        prob["robots"] = pos
        if extras:
            if rng.uniform() < 0.25:
                add_workspace(rng, prob, pos)
            if rng.uniform() < 0.2:
                ok = [bool(rng.uniform() < 0.7) for _ in range(m)]
                prob["sensor_ok"] = ok
        model = Model(prob)
        g0 = model.g_num(np.zeros(2 * m))
        if len(g0) and g0.min() < MARGIN0:
            continue  # the sequential check missed something: reject
        return prob


# ------------------------------------------------------------------ the robot-limits family
def random_limits(rng):
    """The flyable formulation's limits, each part randomised: the norm speed bound (75 %) or
    the box, an acceleration bound (80 %), a standoff (70 %). Every field is written out."""
    lim = {
        "speed": float(rng.uniform(0.5, 2.0)),
        "speed_bound": "norm" if rng.uniform() < 0.75 else "box",
        "accel": float(rng.uniform(0.5, 5.0)) if rng.uniform() < 0.8 else "none",
        "standoff": float(rng.uniform(0.3, 1.5)) if rng.uniform() < 0.7 else "none",
        "standoff_eps": float(rng.uniform(0.02, 0.3)),
    }
    return lim


def propose_velocity(rng, lim):
    """A reported velocity inside the speed bound: 35 % near its edge (0.85-0.97 of it), so
    that the acceleration disc around it reaches past the speed bound."""
    v = lim["speed"]
    near = rng.uniform() < 0.35
    if lim["bound"] == "norm":
        th = rng.uniform(0, 2 * math.pi)
        r = v * (rng.uniform(0.85, 0.97) if near else rng.uniform(0.0, 0.85))
        return np.array([r * math.cos(th), r * math.sin(th)])
    u = rng.uniform(-0.97 * v, 0.97 * v, 2)
    if near:
        k = int(rng.integers(2))
        u[k] = rng.choice([-1.0, 1.0]) * v * rng.uniform(0.85, 0.97)
    return u


def standoff_zones(prob, lim):
    """(mean, cov, c, d_s) of each target's standoff: centred on N(mu_j, cov_j + q*I)."""
    if lim["standoff"] is None:
        return []
    q = prob.get("process_noise", 0.0)
    cs = c_sense(lim["standoff_eps"])
    return [(t["mean"], (np.asarray(t["cov"]) + q * np.eye(2)).tolist(), cs, lim["standoff"])
            for t in prob["targets"]]


def robot_ok_limits(x, v, i, pos, vel, prob, lim, keep):
    """Robot i at x reporting v: are all constraints that involve it and robots < i satisfied
    by >= MARGIN0 at the solver's rest command (v under an acceleration bound, else 0), in the
    barrier form when there is one?"""
    dt = prob["dt"]
    rest = (lambda w: np.asarray(w)) if lim["accel"] is not None else (lambda w: np.zeros(2))
    xi = np.asarray(x)
    yi = xi + dt * rest(v)
    if lim["bound"] == "norm" and 1 - (rest(v) @ rest(v)) / lim["speed"] ** 2 < MARGIN0:
        return False
    if np.any(np.abs(rest(v)) > 0.97 * lim["speed"]):
        return False
    for z in prob["sensing_zones"]:
        cz = c_sense(z["eps"])
        hx = zone_term(xi, z["mean"], z["cov"], cz) - z["radius"]
        if zone_term(yi, z["mean"], z["cov"], cz) - z["radius"] - keep * max(hx, 0.0) < MARGIN0:
            return False
    for mean, cov, cs, ds in standoff_zones(prob, lim):
        hx = zone_term(xi, mean, cov, cs) - ds
        if zone_term(yi, mean, cov, cs) - ds - keep * hx < MARGIN0:
            return False
    cr2 = prob["comm_range"] ** 2
    dmin = prob["min_separation"]
    for j in range(i):
        xj = np.asarray(pos[j])
        yj = xj + dt * rest(vel[j])
        if float((yi - yj) @ (yi - yj)) - dmin * dmin < MARGIN0:
            return False
        dx = math.sqrt(float((xi - xj) @ (xi - xj)))
        if dx * dx <= cr2:
            dy = math.sqrt(float((yi - yj) @ (yi - yj)))
            for z in prob["comm_zones"]:
                cz = c_comm(z["eps"])
                for (pa, qa) in ((xi, yi), (xj, yj)):
                    hx = zone_term(pa, z["mean"], z["cov"], cz) - z["delta"] * dx
                    hy = zone_term(qa, z["mean"], z["cov"], cz) - z["delta"] * dy
                    if hy - keep * max(hx, 0.0) < MARGIN0:
                        return False
    return True


def propose_limits(rng, i, pos, prob, lim):
    """A candidate (position, velocity): as `propose`, or (30 % with a standoff) just outside
    a target's standoff, or, under an acceleration bound, a little inside it moving away (the
    barrier form's recovery path)."""
    so = standoff_zones(prob, lim)
    v = propose_velocity(rng, lim)
    if so and rng.uniform() < 0.3:
        mean, cov, cs, ds = so[rng.integers(len(so))]
        th = rng.uniform(0, 2 * math.pi)
        a = np.array([math.cos(th), math.sin(th)])
        sig = math.sqrt(a @ np.asarray(cov) @ a)
        if lim["accel"] is not None and rng.uniform() < 0.25:
            dist = ds + cs * sig - rng.uniform(0.0, 0.1)
            v = -a * lim["speed"] * rng.uniform(0.6, 0.95) / (1.0 if lim["bound"] == "norm"
                                                             else max(abs(a[0]), abs(a[1])))
        else:
            dist = ds + cs * sig + rng.uniform(MARGIN0, 0.4)
        return np.asarray(mean) - dist * a, v
    return propose(rng, i, pos, prob), v


def generate_limits(rng, wc_lo, wc_hi):
    """An instance of the robot-limits family (README, "The robot limits"): the flyable
    formulation with random limits, reported velocities, and the rest command feasible by
    >= MARGIN0 (as u = 0 is for the paper's instances)."""
    while True:
        m, prob = base_problem(rng, wc_lo, wc_hi, max_robots=12)
        lim_file = random_limits(rng)
        prob["formulation"] = "flyable"
        prob["limits"] = lim_file
        lim = limits_of(prob)
        keep = 0.0
        if lim["accel"] is not None:
            keep = 1.0 - min(1.0, lim["accel"] * prob["dt"] / lim["speed"])
        if rng.uniform() < 0.15:
            prob["control"] = "squared"
        pos, vel = [], []
        failed = False
        for i in range(m):
            for _ in range(400):
                x, v = propose_limits(rng, i, pos, prob, lim)
                if (np.all(x >= 0) and np.all(x <= SIDE)
                        and robot_ok_limits(x, v, i, pos, vel, prob, lim, keep)):
                    pos.append([float(x[0]), float(x[1])])
                    vel.append([float(v[0]), float(v[1])])
                    break
            else:
                failed = True
                break
        if failed:
            continue
        prob["robots"] = pos
        prob["velocities"] = vel
        if rng.uniform() < 0.15:
            p = np.asarray(pos)
            ys = p + prob["dt"] * np.asarray(vel) if lim["accel"] is not None else p
            add_workspace(rng, prob, np.vstack([p, ys]))
        model = Model(prob)
        u0 = rest_command(prob)
        g0 = model.g_num(u0)
        if len(g0) and g0.min() < MARGIN0:
            continue  # the sequential check missed something: reject
        if np.min(np.concatenate([u0 - model.lo, model.hi - u0])) <= 0:
            continue
        return prob

def limits_of(prob):
    """The robots' limits as the problem file states them, with the formulation's defaults
    (README "vigil solve", scenarios/README.md "Robot limits"): speed 1; bound "norm" (flyable)
    or "box" (paper); accel 2 (flyable) or none (paper); no standoff; eps_s 0.05."""
    paper = prob.get("formulation", "flyable") == "paper"
    lim = prob.get("limits", {})

    def bound(key, flyable):
        v = lim.get(key)
        if v == "none":
            return None
        if v is None:
            return None if paper else flyable
        return float(v)

    return {
        "speed": float(lim.get("speed", 1.0)),
        "bound": lim.get("speed_bound", "box" if paper else "norm"),
        "accel": bound("accel", 2.0),
        "standoff": bound("standoff", None),
        "standoff_eps": float(lim.get("standoff_eps", 0.05)),
    }


def rest_command(prob):
    """The command the solver's start blends toward (problem.rs, `rest_command`): the reported
    velocity under an acceleration bound, else 0; clamped 1 % of the box width inside the box
    as the solver's start is (solver/phase.rs)."""
    m = len(prob["robots"])
    vel = prob.get("velocities", [[0.0, 0.0]] * m)
    u = np.zeros(2 * m)
    if limits_of(prob)["accel"] is not None:
        u = np.asarray(vel, dtype=float).ravel()
    lo, hi = command_box(prob)
    inset = 0.01 * (hi - lo)
    return np.clip(u, lo + inset, hi - inset)


def command_box(prob):
    """|u_ik| <= speed (per-axis half-width, both bounds), intersected with the workspace box
    (ws - x)/dt, each end clamped to [-speed, speed]."""
    m = len(prob["robots"])
    dt = prob["dt"]
    umax = limits_of(prob)["speed"]
    x = np.asarray(prob["robots"], dtype=float)
    lo = np.full(2 * m, -umax)
    hi = np.full(2 * m, umax)
    ws = prob.get("workspace")
    if ws:
        for i in range(m):
            for k in range(2):
                lo[2 * i + k] = min(max((ws["min"][k] - x[i, k]) / dt, -umax), umax)
                hi[2 * i + k] = min(max((ws["max"][k] - x[i, k]) / dt, -umax), umax)
    return lo, hi


# ----------------------------------------------------------------------------- model
class Model:
    """Independent CasADi formulation of eq. 14."""

    def __init__(self, prob):
        self.prob = prob
        m = len(prob["robots"])
        self.m = m
        dt = prob["dt"]
        x = np.asarray(prob["robots"], dtype=float)
        sen = dict(DEFAULT_SENSOR)
        sen.update(prob.get("sensor", {}))
        eta = prob.get("eta", 1e-4)
        qn = prob.get("process_noise", 0.0)
        ok = prob.get("sensor_ok", [True] * m)
        u = ca.SX.sym("u", 2 * m)
        self.u = u
        y = [ca.vertcat(x[i, 0] + dt * u[2 * i], x[i, 1] + dt * u[2 * i + 1]) for i in range(m)]

        # objective
        tr_sum = 0
        self.trace_exprs = []
        for t in prob["targets"]:
            mu = np.asarray(t["mean"], dtype=float)
            a_mat = np.asarray(t["cov"], dtype=float) + qn * np.eye(2)
            ainv = np.linalg.inv(a_mat)
            j00, j01, j11 = ainv[0, 0], 0.5 * (ainv[0, 1] + ainv[1, 0]), ainv[1, 1]
            for i in range(m):
                if not ok[i]:
                    continue
                px = y[i][0] - mu[0]
                py = y[i][1] - mu[1]
                s = px * px + py * py + 1e-4
                d = ca.sqrt(s)
                aa = sen["range_peak"] * ca.exp(-sen["range_shape"] * d) + 1e-4
                bb = sen["bearing_peak"] * ca.exp(-sen["bearing_shape"] * d) + 1e-4
                al = aa / s
                be = bb / (s * s)
                qx, qy = py, -px
                j00 = j00 + al * px * px + be * qx * qx
                j01 = j01 + al * px * py + be * qx * qy
                j11 = j11 + al * py * py + be * qy * qy
            tr = (j00 + j11) / (j00 * j11 - j01 * j01)  # tr of the 2x2 inverse
            self.trace_exprs.append(tr)
            tr_sum = tr_sum + tr
        ctl = 0
        for i in range(m):
            n2 = u[2 * i] ** 2 + u[2 * i + 1] ** 2
            ctl = ctl + (ca.sqrt(n2 + eta * eta) if prob.get("control", "norm") == "norm" else n2)
        f = prob["w_trace"] * tr_sum + prob["w_control"] * ctl

        # constraints, in the README's order, each with its (kind, robots, zone) key
        g, keys = [], []
        cr2 = prob["comm_range"] ** 2
        lim = limits_of(prob)
        vel = np.asarray(prob.get("velocities", [[0.0, 0.0]] * m), dtype=float)
        # The barrier form under an acceleration bound (problem.rs "The barrier form"): each
        # zone's margin h may shrink by at most the fraction gamma per tick.
        keep = 0.0
        if lim["accel"] is not None:
            keep = 1.0 - min(1.0, lim["accel"] * dt / lim["speed"])

        def zterm(yi, mean, cov, cz):
            # m(y) = D - c*sigma(v), v = mean - y (risk.rs); works on numbers and on SX
            vx = mean[0] - yi[0]
            vy = mean[1] - yi[1]
            vv = vx * vx + vy * vy
            vsv = cov[0][0] * vx * vx + (cov[0][1] + cov[1][0]) * vx * vy + cov[1][1] * vy * vy
            return ca.sqrt(vv) - cz * ca.sqrt(vsv / vv)

        def num(e):
            return float(ca.DM(e))

        # the standoff zones: eq. 11's form centred on each target's predicted position
        # N(mu_j, A_j), A_j = cov + q*I (the objective's A_j), radius d_s, c from eps_s
        standoffs = []
        if lim["standoff"] is not None:
            cs = c_sense(lim["standoff_eps"])
            for t in prob["targets"]:
                a_mat = (np.asarray(t["cov"], dtype=float) + qn * np.eye(2)).tolist()
                standoffs.append((t["mean"], a_mat, cs, lim["standoff"]))

        nbr = [
            [j for j in range(m) if j != i and float(((x[i] - x[j]) ** 2).sum()) <= cr2]
            for i in range(m)
        ]
        for i in range(m):
            for l, z in enumerate(prob["sensing_zones"]):
                cz = c_sense(z["eps"])
                h = zterm(y[i], z["mean"], z["cov"], cz) - z["radius"]
                if keep > 0:
                    h = h - keep * max(num(zterm(x[i], z["mean"], z["cov"], cz)) - z["radius"], 0.0)
                g.append(h)
                keys.append(("sensing", (i,), l))
            for j, (mean, cov, cs, ds) in enumerate(standoffs):
                h = zterm(y[i], mean, cov, cs) - ds
                if lim["accel"] is not None:
                    # The braking-aware standoff (problem.rs): the radius grows by the stopping
                    # distance k(s) = s~^2/(2a) of the closing speed s = u.a_hat toward the
                    # target (vigil solve's targets are at rest: v_j = 0, V_j = 0), with
                    # s~ = (s + sqrt(s^2 + (a dt)^2))/2; the radius d_s is floored at the term
                    # m - k reached by 3/4 of the full escape u_esc = v_i - 3/4 a dt a_hat
                    # (scaled into the speed disc under the norm bound).
                    acc = lim["accel"]
                    dvec = np.asarray(mean, dtype=float) - x[i]
                    ahat = dvec / np.sqrt(float(dvec @ dvec))

                    def kstop(ux, uy, ahat=ahat, acc=acc):
                        sc = ux * ahat[0] + uy * ahat[1]
                        st = 0.5 * (sc + ca.sqrt(sc * sc + (acc * dt) ** 2))
                        return st * st / (2 * acc)

                    esc = vel[i] - 0.75 * acc * dt * ahat
                    if lim["bound"] == "norm":
                        nrm = float(np.linalg.norm(esc))
                        if nrm > lim["speed"]:
                            esc = esc * (lim["speed"] / nrm)
                    at = x[i] + dt * esc
                    floor = num(zterm(at, mean, cov, cs)) - num(kstop(float(esc[0]), float(esc[1])))
                    h = zterm(y[i], mean, cov, cs) - kstop(u[2 * i], u[2 * i + 1]) - min(ds, floor)
                g.append(h)
                keys.append(("standoff", (i,), j))
            if lim["bound"] == "norm":
                r = lim["speed"] * dt
                w = y[i] - x[i]
                g.append(1 - (w[0] ** 2 + w[1] ** 2) / (r * r))
                keys.append(("speed", (i,), None))
            if lim["accel"] is not None:
                r = lim["accel"] * dt * dt
                w = y[i] - (x[i] + dt * vel[i])
                g.append(1 - (w[0] ** 2 + w[1] ** 2) / (r * r))
                keys.append(("accel", (i,), None))
            for k, z in enumerate(prob["comm_zones"]):
                cz = c_comm(z["eps"])
                mk = zterm(y[i], z["mean"], z["cov"], cz)
                mkx = num(zterm(x[i], z["mean"], z["cov"], cz))
                for j in nbr[i]:
                    dij = ca.sqrt((y[i][0] - y[j][0]) ** 2 + (y[i][1] - y[j][1]) ** 2)
                    h = mk - z["delta"] * dij
                    if keep > 0:
                        hx = mkx - z["delta"] * float(np.linalg.norm(x[i] - x[j]))
                        h = h - keep * max(hx, 0.0)
                    g.append(h)
                    keys.append(("comm", (i, j), k))
        dmin2 = prob["min_separation"] ** 2
        for i in range(m):
            for j in range(i + 1, m):
                g.append((y[i][0] - y[j][0]) ** 2 + (y[i][1] - y[j][1]) ** 2 - dmin2)
                keys.append(("separation", (i, j), None))
        self.keys = keys
        self.f = f
        self.g = ca.vertcat(*g) if g else ca.SX(0, 1)
        self.ng = len(g)
        self.lo, self.hi = command_box(prob)
        self.fg = ca.Function("fg", [u], [f, self.g, ca.vertcat(*self.trace_exprs)])

    def f_num(self, u):
        return float(self.fg(u)[0])

    def g_num(self, u):
        return np.asarray(self.fg(u)[1]).ravel()

    def traces_num(self, u):
        return np.asarray(self.fg(u)[2]).ravel()

    def box_violation(self, u):
        u = np.asarray(u)
        return float(max(0.0, np.max(self.lo - u), np.max(u - self.hi)))

    def ipopt(self, x0, warm):
        """IPOPT from x0; if it fails, retry with IPOPT's default bound relaxation (1e-8) and
        then with the adaptive barrier strategy. Returns the first good run (or the last)."""
        tried = []
        for extra in ({}, {"ipopt.bound_relax_factor": 1e-8}, {"ipopt.mu_strategy": "adaptive"}):
            r = self.ipopt_once(x0, warm, extra)
            r["variant"] = len(tried)
            tried.append(r)
            if ipopt_good(r):
                break
        r["t_ipopt_total_s"] = sum(t["t_ipopt_s"] for t in tried)
        return r

    def ipopt_once(self, x0, warm, extra):
        opts = {
            "ipopt.tol": 1e-9,
            "ipopt.max_iter": 3000,
            "ipopt.hessian_approximation": "exact",
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.bound_relax_factor": 0.0,
            "print_time": False,
        }
        if warm:
            opts.update({"ipopt.mu_init": 1e-6, "ipopt.bound_push": 1e-8, "ipopt.bound_frac": 1e-8})
        opts.update(extra)
        nlp = {"x": self.u, "f": self.f, "g": self.g}
        solver = ca.nlpsol("s", "ipopt", nlp, opts)
        t0 = time.perf_counter()
        res = solver(x0=x0, lbx=self.lo, ubx=self.hi, lbg=0.0, ubg=np.inf)
        wall = time.perf_counter() - t0
        st = solver.stats()
        u = np.asarray(res["x"]).ravel()
        g = self.g_num(u)
        viol = max(self.box_violation(u), float(max(0.0, -g.min())) if len(g) else 0.0)
        return {
            "status": st.get("return_status", "?"),
            "success": bool(st.get("success", False)),
            "iters": int(st.get("iter_count", -1)),
            "f": float(res["f"]),
            "u": u.tolist(),
            "viol": viol,
            "t_ipopt_s": float(st.get("t_wall_total", wall)),
            "t_call_s": wall,
            "n_active": int(np.sum(g < 1e-6)) if len(g) else 0,
        }


# ----------------------------------------------------------------------------- checking
def run_host(binary, path):
    p = subprocess.run([binary, "solve", path], capture_output=True, text=True)
    # 3: solved to a verdict of Infeasible (the JSON is printed), README "vigil solve".
    if p.returncode not in (0, 3):
        return {"error": p.stderr.strip(), "rc": p.returncode}
    return json.loads(p.stdout)


def ipopt_good(r):
    return r is not None and r["success"] and r["viol"] <= 1e-8


def classify(rec):
    """The README's classes, in priority order."""
    disagree = (rec["con_missing"] or rec["con_extra"] or not rec["con_order_same"]
                or rec["con_max_abs_diff"] > 1e-9 or rec["obj_eval_rel"] > 1e-9
                or (rec["min_g_ours"] is not None and rec["min_g_ours"] < -1e-9)
                or rec["box_viol_ours"] > 1e-12)
    if disagree:
        return "constraint/objective disagreement"
    if rec["rel"] is None:
        return "IPOPT failed"
    if abs(rec["rel"]) <= 1e-6:
        return "match"
    if rec["rel"] < -1e-6:
        return "IPOPT worse"
    ipw = rec.get("ipw")
    if ipw and ipw.get("success") and abs(ipw["f"] - rec["f_ours"]) <= 1e-6 * abs(rec["f_ours"]):
        return "different local minimum"
    return "our solver stopped early"


def check_instance(prob, path, binary):
    model = Model(prob)
    m = model.m
    host = run_host(binary, path)
    rec = {"file": path, "m": m, "nt": len(prob["targets"]), "ng": model.ng,
           "w_control": prob["w_control"], "control": prob.get("control", "norm"),
           "formulation": prob.get("formulation", "flyable"), "limits": limits_of(prob)}
    if "error" in host:
        rec.update({"status": "HostError", "error": host["error"]})
        return rec
    uo = np.asarray(host["commands"], dtype=float).ravel()
    rec.update({"status": host["status"], "iters": host["iterations"],
                "kkt": host["kkt_residual"], "t_ours_us": host["solve_time_us"]})
    f_mine = model.f_num(uo)
    g_mine = model.g_num(uo)
    rec["f_ours_reported"] = host["objective"]
    rec["f_ours"] = f_mine
    rec["obj_eval_rel"] = abs(host["objective"] - f_mine) / max(abs(f_mine), 1e-300)
    rec["trace_eval_abs"] = float(np.max(np.abs(np.asarray(host["traces"]) - model.traces_num(uo))))
    rec["box_viol_ours"] = model.box_violation(uo)
    rec["min_g_ours"] = float(g_mine.min()) if len(g_mine) else None

    # constraint set and values
    mine = {k: float(v) for k, v in zip(model.keys, g_mine)}
    theirs = {}
    order_theirs = []
    for c in host["constraints"]:
        key = (c["kind"], tuple(c["robots"]), c.get("zone"))
        theirs[key] = float(c["value"])
        order_theirs.append(key)
    missing = [k for k in mine if k not in theirs]
    extra = [k for k in theirs if k not in mine]
    common = [k for k in mine if k in theirs]
    diffs = [abs(mine[k] - theirs[k]) for k in common]
    rec["con_missing"] = [list(map(str, k)) for k in missing][:10]
    rec["con_extra"] = [list(map(str, k)) for k in extra][:10]
    rec["con_order_same"] = order_theirs == model.keys
    rec["con_max_abs_diff"] = max(diffs) if diffs else 0.0
    if diffs:
        worst = common[int(np.argmax(diffs))]
        rec["con_worst"] = [str(worst), mine[worst], theirs[worst]]

    # IPOPT from the solver's start (u = 0, or the reported velocities under an acceleration
    # bound) and from ours
    r0 = model.ipopt(rest_command(prob), warm=False)
    rw = model.ipopt(uo, warm=True)
    for tag, r in (("ip0", r0), ("ipw", rw)):
        rec[tag] = {k: v for k, v in r.items() if k != "u"}
        rec[tag + "_dist"] = float(np.max(np.abs(np.asarray(r["u"]) - uo)))
    good = [r for r in (r0, rw) if ipopt_good(r)]
    if good:
        best = min(good, key=lambda r: r["f"])
        f_best = model.f_num(best["u"])
        rec["f_best"] = f_best
        rec["rel"] = (f_mine - f_best) / abs(f_best)
        # which constraint kinds are active (value < ACTIVE_TOL) at IPOPT's best point
        g_best = model.g_num(best["u"])
        act = collections.Counter(k[0] for k, v in zip(model.keys, g_best) if v < ACTIVE_TOL)
        ub = np.asarray(best["u"])
        n_box = int(np.sum((ub - model.lo < 1e-8) | (model.hi - ub < 1e-8)))
        if n_box:
            act["box"] = n_box
        rec["active"] = dict(sorted(act.items()))
    else:
        rec["f_best"] = None
        rec["rel"] = None
    rec["class"] = classify(rec)
    if rec["class"] != "match" and rec["rel"] is not None:
        rec["probe"] = probe(model, uo, rec["f_ours"])
    return rec


def probe(model, uo, f_ours, per_scale=100, scales=(1e-5, 1e-4, 1e-3)):
    """Is our point a local minimum? The objective at random feasible perturbations of it
    (per_scale samples at each scale, projected into the box): the lowest relative change
    (negative = a nearby lower point exists). Also how many robots stay put (|u_i| < 1e-3), i.e.
    sit in the eta-bowl of the smoothed norm at u = 0."""
    rng = np.random.default_rng(12345)
    worst = 0.0
    for sc in scales:
        for _ in range(per_scale):
            x = np.clip(uo + sc * rng.standard_normal(uo.size), model.lo, model.hi)
            g = model.g_num(x)
            if len(g) and g.min() < 0:
                continue
            worst = min(worst, (model.f_num(x) - f_ours) / abs(f_ours))
    still = int(sum(1 for i in range(model.m) if np.hypot(uo[2 * i], uo[2 * i + 1]) < 1e-3))
    return {"min_rel_change": worst, "robots_still": still, "robots": model.m}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--wc", type=float, nargs=2, default=[1e-5, 1e-2], metavar=("LO", "HI"))
    ap.add_argument("--extras", action="store_true",
                    help="also randomise control=squared, workspace, sensor_ok (beyond the brief)")
    ap.add_argument("--limits", action="store_true",
                    help="the robot-limits family instead: flyable formulation, norm or box "
                         "speed bound, acceleration discs, standoff, reported velocities")
    ap.add_argument("--out", default="tools/ipopt_check/runs/default")
    ap.add_argument("--binary", default="target/release/vigil")
    ap.add_argument("--cases", default="tools/ipopt_check/cases")
    ap.add_argument("--reprobe", metavar="RESULTS",
                    help="only re-run the perturbation probe on the mismatches of RESULTS")
    args = ap.parse_args()
    if args.reprobe:
        recs = [json.loads(l) for l in open(args.reprobe)]
        for rec in recs:
            if rec["class"] != "match" and rec.get("rel") is not None:
                prob = json.load(open(rec["file"]))
                model = Model(prob)
                uo = np.asarray(run_host(args.binary, rec["file"])["commands"]).ravel()
                rec["probe"] = probe(model, uo, rec["f_ours"])
                print(rec["index"], rec["probe"], flush=True)
        with open(args.reprobe, "w") as out:
            for rec in recs:
                out.write(json.dumps(rec) + "\n")
        return

    rng = np.random.default_rng(args.seed)
    inst_dir = os.path.join(args.out, "instances")
    os.makedirs(inst_dir, exist_ok=True)
    os.makedirs(args.cases, exist_ok=True)
    results_path = os.path.join(args.out, "results.jsonl")
    tag = os.path.basename(os.path.normpath(args.out))
    t_start = time.time()
    with open(results_path, "w") as out:
        for n in range(args.n):
            if args.limits:
                prob = generate_limits(rng, args.wc[0], args.wc[1])
            else:
                prob = generate(rng, args.wc[0], args.wc[1], args.extras)
            path = os.path.join(inst_dir, f"{n:04d}.json")
            with open(path, "w") as fh:
                json.dump(prob, fh, indent=1)
            rec = check_instance(prob, path, args.binary)
            rec["index"] = n
            out.write(json.dumps(rec) + "\n")
            out.flush()
            if rec["class"] not in ("match",):
                dst = os.path.join(args.cases, f"{tag}-{n:04d}.json")
                with open(dst, "w") as fh:
                    json.dump(prob, fh, indent=1)
            if rec["class"] != "match" or n % 50 == 0:
                print(f"[{n}] m={rec['m']} status={rec['status']} rel={rec.get('rel')} "
                      f"class={rec['class']}  ({time.time() - t_start:.0f}s)", flush=True)
    print("results:", results_path)


if __name__ == "__main__":
    main()
