"""The 2WD robot's physics and sensors as numba helpers, shared by every path.

The fused whole-population kernel (:mod:`.fastsim`), the step-by-step
Evaluator path (:mod:`.stepsim`) and the Gymnasium environment (:mod:`.env`)
all call these same functions in the same order, so they agree bit for bit.

Conventions: centimetres, seconds, radians inside (degrees in the files);
world frame x right, y up, heading theta counter-clockwise from +x; eq. 4.44 is
written with atan2 in this frame. One control step of ``dt``:

1. :func:`sense` -- six IR beams (eq. 4.43) and two light sensors (eq. 4.44-4.47),
   each plus its noise sample, clipped to [0, 1];
2. the controller maps the readings to two signed wheel speeds in RPM;
3. :func:`advance` -- differential-drive kinematics (eq. 4.38, 4.40, 4.42),
   integrated exactly along the arc over ``dt``, then the collision test and
   the fitness accumulators (eq. 4.53-4.62).

The hot helpers are inlined into their callers at numba-IR level
(``inline="always"``): measured on OA, that halves the D-VPLD kernel's time per
robot step (about 300 -> 150 ns) at the price of a longer first compilation
(cached on disk afterwards).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "NA",
    "NS",
    "NT",
    "PAR",
    "TERMS",
    "advance",
    "ir_dirs",
    "params",
    "rpm_float",
    "rpm_sign_magnitude",
    "sense",
    "start_episode",
    "terms",
    "thermometer",
]

# parameter vector layout (params())
PAR = {name: i for i, name in enumerate((
    "radius", "wheel_r", "track", "max_w", "dt", "ir_min", "ir_max", "light_field", "reach", "straight_tol",
    "width", "height", "walls", "light_x", "light_y", "sector", "v_max", "light_l", "light_r", "max_rpm",
    "n_sectors", "steps", "task", "w_area", "w_avoid", "w_straight", "w_forward", "w_speed"))}
_R, _WR, _TRACK, _MAXW, _DT, _IRMIN, _IRMAX, _LFIELD, _REACH, _STOL = range(10)
_W, _H, _WALLS, _LX, _LY, _SECTOR, _VMAX, _LL, _LR, _MAXRPM, _NSEC, _STEPS, _TASK = range(10, 23)
_WEIGHTS = 23  # eq. 4.52 weights: area, avoidance, straight, forward, speed

# accumulators per robot (acc[...])
A_SURV, A_FREE, A_STRAIGHT, A_FWDFREE, A_SPEED, A_FWD, A_PATH, A_DIST, A_RUN, A_CELLS, A_D0 = range(11)
NA = 11
# state per robot: x, y, theta, status (0 running, 1 crashed / left the arena, 2 reached the light),
# cos theta, sin theta (kept with the heading: each step needs them twice)
NS = 6
RUNNING, CRASHED, REACHED = 0, 1, 2
# fitness terms per start (terms()): column 0 the fitness, then the task's terms
NT = 6
TERMS = {
    "oa": ("fitness", "area", "avoidance", "straight", "forward", "speed"),
    "lf": ("fitness", "reached_light", "path", "avoidance", "forward"),
    "oalf": ("fitness", "reached_light", "path", "avoidance", "forward"),
}
TASK_CODE = {"oa": 0, "lf": 1, "oalf": 2}


def params(cfg, arena) -> np.ndarray:
    """The float64 parameter vector every kernel takes (layout ``PAR``)."""
    lx, ly = arena.light if arena.light is not None else (0.0, 0.0)
    return np.array([
        cfg.radius_cm, cfg.wheel_radius_cm, cfg.diameter_cm, cfg.max_wheel_rad_s, cfg.dt, cfg.ir_min_cm,
        cfg.ir_max_cm, cfg.light_field_deg, cfg.reach_cm, cfg.straight_tolerance, arena.width, arena.height,
        1.0 if arena.walls else 0.0, lx, ly, arena.sector_cm, cfg.v_max_cm_s, cfg.light_angles_deg[0],
        cfg.light_angles_deg[1], cfg.max_rpm, float(arena.n_sectors), float(arena.steps),
        float(TASK_CODE[arena.task]), *cfg.oa_weights,
    ], dtype=np.float64)


@njit(cache=True, nogil=True, inline="always")
def _ray_box(ox, oy, ux, uy, b0, b1, b2, b3):
    """Distance along the ray (o, u) to box [b0, b1, b2, b3] (slab method); inf if missed."""
    tmin = -np.inf
    tmax = np.inf
    if ux != 0.0:
        t1 = (b0 - ox) / ux
        t2 = (b2 - ox) / ux
        tmin = max(tmin, min(t1, t2))
        tmax = min(tmax, max(t1, t2))
    elif ox < b0 or ox > b2:
        return np.inf
    if uy != 0.0:
        t1 = (b1 - oy) / uy
        t2 = (b3 - oy) / uy
        tmin = max(tmin, min(t1, t2))
        tmax = min(tmax, max(t1, t2))
    elif oy < b1 or oy > b3:
        return np.inf
    if tmax < 0.0 or tmax < tmin:
        return np.inf
    return max(tmin, 0.0)


@njit(cache=True, nogil=True, inline="always")
def _ray_walls(ox, oy, ux, uy, w, h):
    """Distance from o (inside the arena) along u to the arena's wall."""
    t = np.inf
    if ux > 0.0:
        t = min(t, (w - ox) / ux)
    elif ux < 0.0:
        t = min(t, -ox / ux)
    if uy > 0.0:
        t = min(t, (h - oy) / uy)
    elif uy < 0.0:
        t = min(t, -oy / uy)
    return max(t, 0.0)


@njit(cache=True, nogil=True)
def _box_dist2(x, y, b0, b1, b2, b3):
    """Squared distance from (x, y) to the box (0 inside it)."""
    dx = max(b0 - x, 0.0, x - b2)
    dy = max(b1 - y, 0.0, y - b3)
    return dx * dx + dy * dy


@njit(cache=True, nogil=True, inline="always")
def ir_distance(x, y, ct, sn, cphi, sphi, par, boxes, near, walls_near):
    """Noise-free beam length rho (cm, capped at ir_max) of the sensor at body angle phi.

    ct, sn: cos and sin of the heading; cphi, sphi: of the sensor's body angle
    (the beam direction is their rotation, which saves two trig calls per beam).
    ``near`` / ``walls_near`` say which obstacles / whether the walls are within reach
    of the beams at all (the others cannot shorten them: skipping them changes nothing).
    """
    ux = ct * cphi - sn * sphi
    uy = sn * cphi + ct * sphi
    ox = x + par[_R] * ux
    oy = y + par[_R] * uy
    rho = par[_IRMAX]
    if walls_near:
        rho = min(rho, _ray_walls(ox, oy, ux, uy, par[_W], par[_H]))
    for i in range(boxes.shape[0]):
        if near[i]:
            rho = min(rho, _ray_box(ox, oy, ux, uy, boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3]))
    return rho


def ir_dirs(cfg) -> np.ndarray:
    """[6, 2] cos and sin of the IR sensors' body angles (what sense() takes)."""
    a = np.radians(np.asarray(cfg.ir_angles_deg, dtype=np.float64))
    return np.ascontiguousarray(np.stack([np.cos(a), np.sin(a)], axis=1))


@njit(cache=True, nogil=True, inline="always")
def light_reading(x, y, th, offset_deg, par):
    """Eq. 4.44-4.47 without noise: 1 - |h - offset| / field inside the sensor's field, else -1 (unseen)."""
    g = math.degrees(math.atan2(par[_LY] - y, par[_LX] - x))
    h = g - math.degrees(th) - offset_deg
    while h > 180.0:
        h -= 360.0
    while h <= -180.0:
        h += 360.0
    if h < -par[_LFIELD] or h > par[_LFIELD]:
        return -1.0
    return 1.0 - abs(h / par[_LFIELD])


@njit(cache=True, nogil=True)
def _clip01(v):
    return 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)  # noqa: FURB136 -- explicit comparisons, as before


@njit(cache=True, nogil=True, inline="always")
def sense(st, par, ir_dirs, boxes, near, noise, r):
    """Readings r[0:6] (IR) and r[6:8] (light L, R) with noise; returns True if an IR beam sees something.

    Only the sensors of the task are computed (OA: IR, LF: light, OA-LF: both); the
    others read 1 (IR, nothing seen) and 0 (light). ``near`` is scratch [B] bool.
    """
    x = st[0]
    y = st[1]
    th = st[2]
    task = int(par[_TASK])
    sees = False
    span = par[_IRMAX] - par[_IRMIN]
    if task != 1:
        reach = par[_R] + par[_IRMAX]
        reach2 = reach * reach
        for i in range(boxes.shape[0]):
            near[i] = _box_dist2(x, y, boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3]) <= reach2
        ct = st[4]
        sn = st[5]
        walls_near = par[_WALLS] != 0.0 and (x < reach or y < reach or par[_W] - x < reach or par[_H] - y < reach)
        for k in range(6):
            rho = ir_distance(x, y, ct, sn, ir_dirs[k, 0], ir_dirs[k, 1], par, boxes, near, walls_near)
            if rho < par[_IRMAX]:
                sees = True
            rho = min(max(rho, par[_IRMIN]), par[_IRMAX])
            r[k] = _clip01((rho - par[_IRMIN]) / span + noise[k])  # eq. 4.43
    else:
        for k in range(6):
            r[k] = 1.0
    if task != 0:
        for k in range(2):
            v = light_reading(x, y, th, par[_LL + k], par)
            r[6 + k] = 0.0 if v < 0.0 else _clip01(v + noise[6 + k])  # eq. 4.46, 4.47
    else:
        r[6] = 0.0
        r[7] = 0.0
    return sees


@njit(cache=True, nogil=True)
def thermometer(v, bits, at):
    """Table 4-16: 0 -> 0000, (0, .25] -> 0001, (.25, .5] -> 0011, (.5, .75] -> 0111, (.75, 1] -> 1111.

    Written LSB first into bits[at : at + 4] (bit k is v > k / 4)."""
    for k in range(4):
        bits[at + k] = 1 if v > 0.25 * k else 0


@njit(cache=True, nogil=True)
def rpm_sign_magnitude(b0, b1, b2, b3, max_rpm):
    """Eq. 4.48: output[3] the sign (1 = negative), output[2:0] the magnitude, over 2**3 - 1."""
    mag = b0 + 2 * b1 + 4 * b2
    return (-max_rpm if b3 else max_rpm) * mag / 7.0


@njit(cache=True, nogil=True)
def rpm_float(out, scale, max_rpm):
    """Eq. 4.50 (F-VPLD, scale 2: outputs in [-2, 2]) and eq. 4.51 (ANN, scale 1)."""
    return max_rpm * out / scale


@njit(cache=True, nogil=True, inline="always")
def _crashed(x, y, par, boxes):
    R = par[_R]
    if par[_WALLS] != 0.0:
        if x - R < 0.0 or y - R < 0.0 or x + R > par[_W] or y + R > par[_H]:
            return True
    elif x < 0.0 or y < 0.0 or x > par[_W] or y > par[_H]:
        return True  # left the open arena
    R2 = R * R
    for i in range(boxes.shape[0]):
        if _box_dist2(x, y, boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3]) < R2:
            return True
    return False


@njit(cache=True, nogil=True, inline="always")
def _visit(x, y, par, explorable, visited, acc):
    s = par[_SECTOR]
    ix = math.floor(x / s)  # an int64 in numba, as in Python
    iy = math.floor(y / s)
    inside = 0 <= iy < explorable.shape[0] and 0 <= ix < explorable.shape[1]
    if inside and explorable[iy, ix] and not visited[iy, ix]:
        visited[iy, ix] = True
        acc[A_CELLS] += 1.0


@njit(cache=True, nogil=True)
def start_episode(start, par, explorable, st, acc, visited):
    """Robot at a start (x, y, heading), accumulators cleared, its sector visited."""
    for i in range(NA):
        acc[i] = 0.0
    visited[:, :] = False
    st[0] = start[0]
    st[1] = start[1]
    st[2] = start[2]
    st[3] = RUNNING
    st[4] = math.cos(start[2])
    st[5] = math.sin(start[2])
    d0 = math.sqrt((par[_LX] - st[0]) ** 2 + (par[_LY] - st[1]) ** 2)
    acc[A_D0] = d0
    acc[A_DIST] = d0
    _visit(st[0], st[1], par, explorable, visited, acc)


@njit(cache=True, nogil=True, inline="always")
def advance(st, acc, rpm_l, rpm_r, sees, par, boxes, explorable, visited):
    """One control step with wheel speeds rpm_l, rpm_r: move, test for a crash, accumulate."""
    k = 2.0 * math.pi / 60.0
    wl = rpm_l * k
    wr = rpm_r * k
    v = par[_WR] * (wr + wl) / 2.0            # eq. 4.40
    om = par[_WR] * (wr - wl) / par[_TRACK]   # eq. 4.38
    dt = par[_DT]
    th = st[2]
    c0 = st[4]
    s0 = st[5]
    if abs(om) * dt < 1e-12:
        x = st[0] + v * dt * c0
        y = st[1] + v * dt * s0
        th1 = th
        c1 = c0
        s1 = s0
    else:  # eq. 4.42 integrated exactly along the arc of radius v / om (eq. 4.39)
        th1 = th + om * dt
        c1 = math.cos(th1)
        s1 = math.sin(th1)
        x = st[0] + v / om * (s1 - s0)
        y = st[1] - v / om * (c1 - c0)
    if th1 > math.pi:
        th1 -= 2.0 * math.pi
    elif th1 <= -math.pi:
        th1 += 2.0 * math.pi
    st[0] = x
    st[1] = y
    st[2] = th1
    st[4] = c1
    st[5] = s1
    acc[A_RUN] += 1.0
    task = int(par[_TASK])
    if task != 0:
        d = math.sqrt((par[_LX] - x) ** 2 + (par[_LY] - y) ** 2)
        acc[A_DIST] = d
    if _crashed(x, y, par, boxes):
        st[3] = CRASHED
    else:
        acc[A_SURV] += 1.0
        fwd = v > 0.0
        if fwd:
            acc[A_FWD] += 1.0
        acc[A_SPEED] += abs(v)
        if not sees:
            acc[A_FREE] += 1.0
            if fwd:
                acc[A_FWDFREE] += 1.0
                if abs(rpm_r - rpm_l) <= par[_STOL] * par[_MAXRPM]:
                    acc[A_STRAIGHT] += 1.0
        _visit(x, y, par, explorable, visited, acc)
        if task != 0 and acc[A_DIST] <= par[_REACH]:
            st[3] = REACHED
            acc[A_DIST] = 0.0
    if task != 0 and acc[A_D0] > 0.0:
        acc[A_PATH] += (acc[A_D0] - acc[A_DIST]) / acc[A_D0]


@njit(cache=True, nogil=True)
def terms(acc, par, out):
    """Fitness terms of one start from its accumulators (eq. 4.52-4.62); out[0] the fitness.

    OA: area, avoidance, straight, forward, speed. LF / OA-LF: reached light, path,
    avoidance, forward (each clipped to [0, 1]; path and reached would be negative
    for a robot that ends farther from the light than it started).
    """
    T = par[_STEPS]
    task = int(par[_TASK])
    if task == 0:
        area = acc[A_CELLS] / par[_NSEC]
        avoid = acc[A_SURV] / T
        straight = acc[A_STRAIGHT] / acc[A_FREE] if acc[A_FREE] > 0 else 0.0
        forward = acc[A_FWDFREE] / acc[A_FREE] if acc[A_FREE] > 0 else 0.0
        speed = acc[A_SPEED] / (T * par[_VMAX])
        out[1] = area
        out[2] = avoid
        out[3] = straight
        out[4] = forward
        out[5] = speed
        w = _WEIGHTS
        out[0] = par[w] * area + par[w + 1] * avoid + par[w + 2] * straight + par[w + 3] * forward + par[w + 4] * speed
    else:
        d0 = acc[A_D0]
        rest = T - acc[A_RUN]  # steps after the run ended: the distance stays where it was
        path = acc[A_PATH] + rest * ((d0 - acc[A_DIST]) / d0)
        reached = _clip01(1.0 - acc[A_DIST] / d0)
        fpath = _clip01(path / T)
        # a run that ended at the light did not crash: it travelled the whole time without crashing
        avoid = (acc[A_SURV] + (rest if acc[A_SURV] == acc[A_RUN] else 0.0)) / T
        forward = acc[A_FWD] / acc[A_RUN] if acc[A_RUN] > 0 else 0.0
        out[1] = reached
        out[2] = fpath
        out[3] = avoid
        out[4] = forward
        out[5] = 0.0
        out[0] = 100.0 * reached * fpath * avoid * forward
