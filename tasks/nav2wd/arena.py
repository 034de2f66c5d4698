"""Arenas as data files (TOML or JSON), validated with errors that name the field.

An arena is a rectangle ``size_cm = [W, H]`` with the origin in its lower-left
corner, ``boundary = "wall"`` (a wall the IR beams see and the robot crashes
into) or ``"open"`` (no wall: a robot whose centre leaves the rectangle has
left the arena, which ends its run like a crash), axis-aligned box obstacles
``box_cm = [x0, y0, x1, y1]``, the light ``light_cm`` (LF and OA-LF), the
starts ``at_cm`` + ``heading_deg`` (counter-clockwise from +x), the run length
``duration_s`` and the sector size of the explored-area term (eq. 4.53). A
sector is explorable unless its centre lies in an obstacle.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import VpldError, unknown_key
from .config import TASKS, NavConfig

__all__ = ["Arena", "load_arena", "task_arena"]

_KEYS = {"name", "task", "description", "size_cm", "boundary", "duration_s", "sector_cm", "light_cm",
         "expected_sectors", "obstacles", "starts"}
# Obstacles thinner than one control step's travel could be tunnelled through
# (collisions are checked after each 50 ms step); 2 cm is safe below 40 cm/s.
MIN_OBSTACLE_CM = 2.0


@dataclass(frozen=True, eq=False)
class Arena:
    name: str
    task: str
    width: float
    height: float
    walls: bool
    duration_s: float
    steps: int
    sector_cm: float
    light: tuple[float, float] | None
    boxes: np.ndarray        # [B, 4] x0, y0, x1, y1 (cm)
    starts: np.ndarray       # [S, 3] x, y (cm), heading (rad)
    explorable: np.ndarray   # [ny, nx] bool
    source: str

    @property
    def n_sectors(self) -> int:
        return int(self.explorable.sum())

    @property
    def n_starts(self) -> int:
        return int(self.starts.shape[0])

    def light_xy(self) -> np.ndarray:
        return np.array(self.light if self.light is not None else (0.0, 0.0), dtype=np.float64)

    def summary(self) -> dict:
        return {
            "name": self.name, "task": self.task, "size_cm": [self.width, self.height],
            "boundary": "wall" if self.walls else "open", "duration_s": self.duration_s, "steps": self.steps,
            "obstacles": self.boxes.tolist(), "light_cm": None if self.light is None else list(self.light),
            "starts": [[float(x), float(y), round(math.degrees(h), 6)] for x, y, h in self.starts],
            "sectors": self.n_sectors, "source": self.source,
        }


def _num(v: Any, src: str, field: str, *, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
        raise VpldError(source=src, field=field, value=v, expected="a positive number" if positive else "a finite number")
    return float(v)


def _vec(v: Any, n: int, src: str, field: str, what: str) -> list[float]:
    if not isinstance(v, list) or len(v) != n:
        raise VpldError(source=src, field=field, value=v, expected=what)
    return [_num(x, src, f"{field}[{i}]") for i, x in enumerate(v)]


def _read(path: Path) -> dict:
    src = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise VpldError("no such file", source=src) from None
    except (OSError, UnicodeDecodeError) as err:
        raise VpldError(f"cannot read arena file: {err}", source=src) from None
    try:
        data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        raise VpldError(f"cannot parse arena file: {err}", source=src) from None
    if not isinstance(data, dict):
        raise VpldError(source=src, value=type(data).__name__, expected="an arena table")
    return data


def _box_distance(x: float, y: float, b: np.ndarray) -> float:
    dx = max(b[0] - x, 0.0, x - b[2])
    dy = max(b[1] - y, 0.0, y - b[3])
    return math.hypot(dx, dy)


def load_arena(path: str | Path, cfg: NavConfig, task: str | None = None) -> Arena:
    """Read and validate an arena file; ``task`` (if given) must match its ``task``."""
    p = Path(path)
    src = str(p)
    d = _read(p)
    for k in d:
        if k not in _KEYS:
            raise unknown_key(k, _KEYS, source=src)
    for k in ("name", "task", "size_cm", "boundary", "duration_s", "starts"):
        if k not in d:
            raise VpldError("missing key", source=src, field=k)
    t = d["task"]
    if t not in TASKS:
        raise VpldError(source=src, field="task", value=t, expected=" | ".join(TASKS))
    if task is not None and t != task:
        raise VpldError("arena made for another task", source=src, field="task", value=t, expected=repr(task))
    w, h = _vec(d["size_cm"], 2, src, "size_cm", "[width, height] in cm")
    if w <= cfg.diameter_cm or h <= cfg.diameter_cm:
        raise VpldError(source=src, field="size_cm", value=d["size_cm"], expected=f"both sides larger than the robot ({cfg.diameter_cm} cm)")
    if d["boundary"] not in ("wall", "open"):
        raise VpldError(source=src, field="boundary", value=d["boundary"], expected="'wall' or 'open'")
    walls = d["boundary"] == "wall"
    dur = _num(d["duration_s"], src, "duration_s", positive=True)
    steps = round(dur / cfg.dt)
    if steps < 1 or abs(steps * cfg.dt - dur) > 1e-9 * max(1.0, dur):
        raise VpldError(source=src, field="duration_s", value=dur, expected=f"a whole number of {cfg.dt} s control steps")
    sector = _num(d.get("sector_cm", 25.0), src, "sector_cm", positive=True)
    R = cfg.radius_cm
    obs = d.get("obstacles", [])
    if not isinstance(obs, list):
        raise VpldError(source=src, field="obstacles", value=obs, expected="a list of {box_cm = [x0, y0, x1, y1]}")
    boxes = np.zeros((len(obs), 4))
    for i, o in enumerate(obs):
        f = f"obstacles[{i}]"
        if not isinstance(o, dict) or set(o) != {"box_cm"}:
            raise VpldError(source=src, field=f, value=o, expected="{box_cm = [x0, y0, x1, y1]}")
        b = _vec(o["box_cm"], 4, src, f"{f}.box_cm", "[x0, y0, x1, y1] in cm")
        if b[2] - b[0] < MIN_OBSTACLE_CM or b[3] - b[1] < MIN_OBSTACLE_CM:
            raise VpldError(source=src, field=f"{f}.box_cm", value=b, expected=f"x0 < x1, y0 < y1, each side at least {MIN_OBSTACLE_CM} cm")
        if b[0] < 0 or b[1] < 0 or b[2] > w or b[3] > h:
            raise VpldError(source=src, field=f"{f}.box_cm", value=b, expected=f"inside the arena [0, {w}] x [0, {h}]")
        boxes[i] = b
    light = None
    if t in ("lf", "oalf"):
        if "light_cm" not in d:
            raise VpldError("missing key (LF and OA-LF arenas have a light)", source=src, field="light_cm")
        lx, ly = _vec(d["light_cm"], 2, src, "light_cm", "[x, y] in cm")
        if not (0 <= lx <= w and 0 <= ly <= h) or any(_box_distance(lx, ly, b) == 0 for b in boxes):
            raise VpldError(source=src, field="light_cm", value=[lx, ly], expected="a point in the arena, outside every obstacle")
        light = (lx, ly)
    elif "light_cm" in d:
        raise VpldError(source=src, field="light_cm", value=d["light_cm"], expected="no light in an OA arena")
    st = d["starts"]
    if not isinstance(st, list) or not st:
        raise VpldError(source=src, field="starts", value=st, expected="at least one {at_cm = [x, y], heading_deg = a}")
    starts = np.zeros((len(st), 3))
    for i, s in enumerate(st):
        f = f"starts[{i}]"
        if not isinstance(s, dict) or set(s) != {"at_cm", "heading_deg"}:
            raise VpldError(source=src, field=f, value=s, expected="{at_cm = [x, y], heading_deg = a}")
        x, y = _vec(s["at_cm"], 2, src, f"{f}.at_cm", "[x, y] in cm")
        a = _num(s["heading_deg"], src, f"{f}.heading_deg")
        margin = R if walls else 0.0
        if not (margin <= x <= w - margin and margin <= y <= h - margin):
            raise VpldError("robot starts outside the arena" + (" or in a wall" if walls else ""), source=src,
                            field=f"{f}.at_cm", value=[x, y],
                            expected=f"the robot body (radius {R} cm) inside [0, {w}] x [0, {h}]")
        for j, b in enumerate(boxes):
            if _box_distance(x, y, b) < R:
                raise VpldError(f"robot starts inside obstacle {j} {b.tolist()}", source=src, field=f"{f}.at_cm",
                                value=[x, y], expected=f"the robot body (radius {R} cm) clear of every obstacle")
        if light is not None and math.hypot(x - light[0], y - light[1]) <= cfg.reach_cm:
            raise VpldError("robot starts at the light", source=src, field=f"{f}.at_cm", value=[x, y],
                            expected=f"more than light.reach_cm = {cfg.reach_cm} cm from the light")
        starts[i] = (x, y, math.radians(a))
    nx, ny = max(1, math.ceil(w / sector - 1e-9)), max(1, math.ceil(h / sector - 1e-9))
    explorable = np.ones((ny, nx), dtype=bool)
    for iy in range(ny):
        for ix in range(nx):
            cx, cy = (ix + 0.5) * sector, (iy + 0.5) * sector
            if any(b[0] <= cx <= b[2] and b[1] <= cy <= b[3] for b in boxes):
                explorable[iy, ix] = False
    if "expected_sectors" in d:
        e = d["expected_sectors"]
        if e != int(explorable.sum()):
            raise VpldError("explorable sectors differ from the file's expectation", source=src,
                            field="expected_sectors", value=e, expected=f"{int(explorable.sum())} (computed)")
    name = d["name"]
    if not isinstance(name, str) or not name:
        raise VpldError(source=src, field="name", value=name, expected="a non-empty string")
    return Arena(name, t, w, h, walls, dur, steps, sector, light, boxes, starts, explorable, src)


def task_arena(cfg: NavConfig, task: str, which: str) -> Arena:
    """The shipped evolve / test arena of ``task``; ``which`` may also be an arena file path."""
    if task not in TASKS:
        raise VpldError(field="--task", value=task, expected=" | ".join(TASKS))
    if which in ("evolve", "test"):
        return load_arena(cfg.arena_path(task, which), cfg, task)
    return load_arena(which, cfg, task)
