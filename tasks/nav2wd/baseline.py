"""A straightforward per-step Python simulation, kept as the benchmark baseline (and a second opinion).

As the thesis's Python scripts would: for each individual, each start, each
50 ms step -- cast the six beams against the walls and every obstacle in
plain Python, compute the light readings, run each wheel unit with the
per-FAB Python VPLD (vpld_hw.soft.reference, thesis Fig. 3-4 to 3-7) or a
Python-loop ANN, move the robot and update the fitness counters. Written
independently of :mod:`.physics` from the same equations.
"""

from __future__ import annotations

import math

import numpy as np

from ...ann import genes_to_values
from ...soft.reference import fe_functions, feed_forward_vpld

__all__ = ["baseline_terms"]


def _ray_box(ox, oy, ux, uy, b):
    tmin, tmax = -math.inf, math.inf
    for o, u, lo, hi in ((ox, ux, b[0], b[2]), (oy, uy, b[1], b[3])):
        if u != 0.0:
            t1, t2 = (lo - o) / u, (hi - o) / u
            tmin, tmax = max(tmin, min(t1, t2)), min(tmax, max(t1, t2))
        elif o < lo or o > hi:
            return math.inf
    return math.inf if tmax < 0.0 or tmax < tmin else max(tmin, 0.0)


def _box_dist(x, y, b):
    dx, dy = max(b[0] - x, 0.0, x - b[2]), max(b[1] - y, 0.0, y - b[3])
    return dx * dx + dy * dy  # squared


def _controller(ctl, genome):
    """A Python callable readings[8] -> (rpm_left, rpm_right) for one genome."""
    sens = [int(i) for i in ctl.sensors]
    max_rpm = ctl.cfg.max_rpm
    if ctl.kind == "ann":
        layers = {u: [genes_to_values(genome[b]).tolist() for b in ctl.nets[u].block_names] for u in ("left", "right")}

        def ann(x, ls):
            for rows in ls:
                x = [math.tanh(sum((w * v for w, v in zip(row[:-1], x)), row[-1])) for row in rows]
            return x[0]

        def run_ann(r):
            x = [0.0, 1.0] + [r[i] for i in sens]
            return tuple(max_rpm * ann(x, layers[u]) for u in ("left", "right"))

        return run_ann
    arch = ctl.arch
    funcs = fe_functions(arch.table)
    zero = 0 if ctl.kind == "dvpld" else 0.0
    s = arch.layer_start
    cbs = {u: [np.asarray(genome[u]).tolist()[s[i] : s[i + 1]] for i in range(arch.n_layers)] for u in ("left", "right")}

    def run_vpld(r):
        if ctl.kind == "dvpld":
            x = [0, 1]
            for i in sens:
                x += [1 if r[i] > 0.25 * k else 0 for k in range(4)]  # table 4-16
        else:
            x = [0.0, 1.0] + [r[i] for i in sens]
        rpm = []
        for u in ("left", "right"):
            o = feed_forward_vpld(x, cbs[u], funcs, zero)
            if ctl.kind == "dvpld":
                rpm.append((-max_rpm if o[3] else max_rpm) * (o[0] + 2 * o[1] + 4 * o[2]) / 7.0)  # eq. 4.48
            else:
                rpm.append(max_rpm * o[0] / 2.0)  # eq. 4.50
        return tuple(rpm)

    return run_vpld


def baseline_terms(ctl, arena, genome: dict, noise: np.ndarray) -> np.ndarray:
    """One genome on every start: terms [S, NT] (as physics.terms), the slow way."""
    cfg = ctl.cfg
    R, r_w, d, dt = cfg.radius_cm, cfg.wheel_radius_cm, cfg.diameter_cm, cfg.dt
    lo, hi = cfg.ir_min_cm, cfg.ir_max_cm
    W, H, walls = arena.width, arena.height, arena.walls
    boxes = arena.boxes.tolist()
    lx, ly = arena.light if arena.light is not None else (0.0, 0.0)
    T = arena.steps
    ctrl = _controller(ctl, genome)
    task = arena.task
    # beam directions as the heading rotated by each sensor's angle (the same arithmetic as the kernel,
    # so that readings agree to the last bit and no threshold flips between the two)
    ir_cs = [(math.cos(math.radians(a)), math.sin(math.radians(a))) for a in cfg.ir_angles_deg]
    out = np.zeros((arena.n_starts, 6))
    for si, (x, y, th) in enumerate(arena.starts.tolist()):
        nz = noise[si].tolist()
        visited = {(int(x // arena.sector_cm), int(y // arena.sector_cm))}
        d0 = math.sqrt((lx - x) ** 2 + (ly - y) ** 2)
        dist = d0
        surv = free = straight = fwdfree = fwd = run = 0
        speed = path = 0.0
        status = 0
        ct, sn = math.cos(th), math.sin(th)
        for t in range(T):
            r = [1.0] * 6 + [0.0, 0.0]
            sees = False
            if task != "lf":
                for k, (cp, sp) in enumerate(ir_cs):
                    ux, uy = ct * cp - sn * sp, sn * cp + ct * sp
                    ox, oy = x + R * ux, y + R * uy
                    rho = hi
                    if walls:
                        for o, u, size in ((ox, ux, W), (oy, uy, H)):
                            if u > 0:
                                rho = min(rho, (size - o) / u)
                            elif u < 0:
                                rho = min(rho, -o / u)
                    for b in boxes:
                        if _box_dist(x, y, b) <= (R + hi) ** 2:
                            rho = min(rho, _ray_box(ox, oy, ux, uy, b))
                    sees = sees or rho < hi
                    rho = min(max(rho, lo), hi)
                    r[k] = min(1.0, max(0.0, (rho - lo) / (hi - lo) + nz[t][k]))  # eq. 4.43
            if task != "oa":
                g = math.degrees(math.atan2(ly - y, lx - x))
                for k, off in enumerate(cfg.light_angles_deg):
                    h = g - math.degrees(th) - off
                    while h > 180.0:
                        h -= 360.0
                    while h <= -180.0:
                        h += 360.0
                    f = cfg.light_field_deg
                    r[6 + k] = 0.0 if abs(h) > f else min(1.0, max(0.0, 1.0 - abs(h) / f + nz[t][6 + k]))
            rpm_l, rpm_r = ctrl(r)
            k_w = 2.0 * math.pi / 60.0
            wl, wr = rpm_l * k_w, rpm_r * k_w
            v, om = r_w * (wr + wl) / 2.0, r_w * (wr - wl) / d
            if abs(om) * dt < 1e-12:
                x, y = x + v * dt * ct, y + v * dt * sn
            else:
                th1 = th + om * dt
                c1, s1 = math.cos(th1), math.sin(th1)
                x, y = x + v / om * (s1 - sn), y - v / om * (c1 - ct)
                ct, sn = c1, s1
                th = th1 - 2 * math.pi if th1 > math.pi else (th1 + 2 * math.pi if th1 <= -math.pi else th1)
            run += 1
            if task != "oa":
                dist = math.sqrt((lx - x) ** 2 + (ly - y) ** 2)
            if walls:
                crash = x - R < 0 or y - R < 0 or x + R > W or y + R > H
            else:
                crash = x < 0 or y < 0 or x > W or y > H
            crash = crash or any(_box_dist(x, y, b) < R * R for b in boxes)
            if crash:
                status = 1
            else:
                surv += 1
                fwd += v > 0
                speed += abs(v)
                if not sees:
                    free += 1
                    fwdfree += v > 0
                    straight += v > 0 and abs(rpm_r - rpm_l) <= cfg.straight_tolerance * cfg.max_rpm
                cell = (int(x // arena.sector_cm), int(y // arena.sector_cm))
                visited.add(cell)
                if task != "oa" and dist <= cfg.reach_cm:
                    status, dist = 2, 0.0
            if task != "oa":
                path += (d0 - dist) / d0
            if status:
                break
        if task == "oa":
            ex = arena.explorable
            cells = sum(1 for ix, iy in visited if 0 <= iy < ex.shape[0] and 0 <= ix < ex.shape[1] and ex[iy, ix])
            w = cfg.oa_weights
            terms = [cells / arena.n_sectors, surv / T, straight / free if free else 0.0,
                     fwdfree / free if free else 0.0, speed / (T * cfg.v_max_cm_s)]
            out[si] = [sum(a * b for a, b in zip(w, terms)), *terms]
        else:
            path += (T - run) * (d0 - dist) / d0
            reached = min(1.0, max(0.0, 1.0 - dist / d0))
            fpath = min(1.0, max(0.0, path / T))
            avoid = (surv + (T - run if status == 2 else 0)) / T
            forward = fwd / run if run else 0.0
            out[si] = [100.0 * reached * fpath * avoid * forward, reached, fpath, avoid, forward, 0.0]
    return out
