"""The closed loop step by step, with the controller on an Evaluator of any backend.

Every 50 ms step: the sensors of all running robots (one numba pass), their
encoding, ONE controller call for the whole population -- ``evaluate_pairs``
(configuration p on input p) of the chosen backend (``soft``, ``soft-fixed``,
``ehw-sim``), or the ANN's batch evaluation -- and the move (one numba pass).
Same physics functions as the fused kernel, so with ``soft`` both give the same
numbers bit for bit (tested); with ``ehw-sim`` this is the hardware in the loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...backends import evaluate_pairs
from .physics import (
    NA,
    NS,
    NT,
    RUNNING,
    advance,
    ir_dirs,
    params,
    sense,
    start_episode,
    terms,
)

__all__ = ["controller_rpm", "simulate_steps"]


@njit(cache=True, nogil=True)
def _start_all(starts, S, par, explorable, states, accs, visited):
    for m in range(states.shape[0]):
        start_episode(starts[m % S], par, explorable, states[m], accs[m], visited[m])


@njit(cache=True, nogil=True)
def _sense_all(idx, S, t, par, dirs, boxes, noise, states, readings, sees):
    near = np.zeros(boxes.shape[0], dtype=np.bool_)
    for q in range(idx.shape[0]):
        m = idx[q]
        sees[q] = sense(states[m], par, dirs, boxes, near, noise[m % S, t], readings[q])


@njit(cache=True, nogil=True)
def _advance_all(idx, rpm, sees, par, boxes, explorable, states, accs, visited):
    for q in range(idx.shape[0]):
        m = idx[q]
        advance(states[m], accs[m], rpm[q, 0], rpm[q, 1], sees[q], par, boxes, explorable, visited[m])


@njit(cache=True, nogil=True)
def _terms_all(accs, par, out):
    for m in range(accs.shape[0]):
        terms(accs[m], par, out[m])


def controller_rpm(ctl, genomes: dict, who: np.ndarray, x: np.ndarray, ev=None) -> np.ndarray:
    """Wheel speeds [n, 2] (left, right) in RPM of genomes ``who`` [n] on inputs x [n, n_in]."""
    max_rpm = ctl.cfg.max_rpm
    n = who.shape[0]
    rpm = np.empty((n, 2))
    if ctl.kind == "ann":
        for u, name in enumerate(("left", "right")):
            net = ctl.nets[name]
            g = {b: genomes[b][who] for b in net.block_names}
            rpm[:, u] = max_rpm * net.evaluate(g, x[:, None, :], check=False)[:, 0, 0] / 1.0  # eq. 4.51
        return rpm
    cfgs = np.concatenate([genomes["left"][who], genomes["right"][who]])
    out = np.asarray(evaluate_pairs(ev, cfgs, np.concatenate([x, x])))
    for u in range(2):
        o = out[u * n : (u + 1) * n]
        if ctl.kind == "dvpld":  # eq. 4.48, the same operations as physics.rpm_sign_magnitude
            mag = o[:, 0].astype(np.int64) + 2 * o[:, 1].astype(np.int64) + 4 * o[:, 2].astype(np.int64)
            rpm[:, u] = np.where(o[:, 3] != 0, -max_rpm, max_rpm) * mag / 7.0
        else:  # eq. 4.50
            rpm[:, u] = max_rpm * o[:, 0].astype(np.float64) / 2.0
    return rpm


def simulate_steps(ctl, arena, genomes: dict, noise: np.ndarray, ev=None, *, record: bool = False):
    """Genomes (block -> [P, ...]) on ``arena`` with noise [S, T, 8]: terms [P, S, NT] (and states).

    ``ev`` is the VPLD Evaluator (vpld_hw.backends.open_evaluator); unused for the ANN.
    """
    P = genomes[ctl.spec.names[0]].shape[0]
    S, T = arena.n_starts, arena.steps
    M = P * S
    par = params(ctl.cfg, arena)
    dirs = ir_dirs(ctl.cfg)
    boxes = np.ascontiguousarray(arena.boxes)
    starts = np.ascontiguousarray(arena.starts)
    noise = np.ascontiguousarray(noise, dtype=np.float64)
    states = np.zeros((M, NS))
    accs = np.zeros((M, NA))
    visited = np.zeros((M, *arena.explorable.shape), dtype=np.bool_)
    _start_all(starts, S, par, arena.explorable, states, accs, visited)
    traj = np.zeros((M, T + 1, 4)) if record else None
    if record:
        traj[:, 0] = states[:, :4]
    readings = np.zeros((M, 8))
    sees = np.zeros(M, dtype=np.bool_)
    for t in range(T):
        idx = np.flatnonzero(states[:, 3] == RUNNING)
        if idx.size == 0:
            if record:
                traj[:, t + 1 :] = states[:, None, :4]
            break
        n = idx.size
        _sense_all(idx, S, t, par, dirs, boxes, noise, states, readings[:n], sees[:n])
        x = ctl.encode(readings[:n])
        rpm = np.ascontiguousarray(controller_rpm(ctl, genomes, idx // S, x, ev))
        _advance_all(idx, rpm, sees[:n], par, boxes, arena.explorable, states, accs, visited)
        if record:
            traj[:, t + 1] = states[:, :4]
    out = np.zeros((M, NT))
    _terms_all(accs, par, out)
    out = out.reshape(P, S, NT)
    return (out, traj.reshape(P, S, T + 1, 4)) if record else out
