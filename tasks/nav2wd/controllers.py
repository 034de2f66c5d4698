"""The 2WD controllers: D-VPLD, F-VPLD and ANN, two units each (left and right wheel).

Both units read the same sensors; unit ``left`` drives the left wheel, ``right``
the right one. Inputs per task (section 4.2.2-4.2.4): logic 0 and logic 1, then
the task's sensors -- OA the six IR readings, LF the two light readings, OA-LF
IR then light.

* D-VPLD (16-4, ``logic21``): each reading as its 4-bit thermometer code
  (table 4-16, LSB first), 26 / 10 / 34 bits; the four output bits are a
  sign-magnitude number, RPM by eq. 4.48.
* F-VPLD (16-1, ``arith21-clamp2``): the readings as floats, 8 / 4 / 10 inputs;
  RPM = RPM_max * output / 2 (eq. 4.50).
* ANN (16 tanh -> 1 tanh): the F-VPLD's inputs; RPM = RPM_max * output (eq. 4.51).
  Other hidden layers (``hidden``, appendix A.2: 4, 8, 16, 16-16, 16-16-16) are
  built the same way, tanh on every layer.

Genome: one block per unit and layer array, so crossover never mixes the
left and the right unit (sections 4.2.2, 4.2.4). VPLD units: the flat CBS with
the per-FAB two-part crossover (Fig. 4-48); ANN units: ``<unit>.L1`` [16, n+1]
and ``<unit>.L2`` [1, 17] with the per-neuron two-part crossover (Fig. 4-51);
with more hidden layers ``<unit>.L1`` .. ``<unit>.L<k+1>``.
"""

from __future__ import annotations

import numpy as np

from ...ann import ANN
from ...arch import Architecture, resolve
from ...errors import VpldError
from ...evolve import GenomeSpec
from .config import TASKS, NavConfig

__all__ = ["CONTROLLERS", "SENSORS", "UNITS", "NavController", "make_controller"]

CONTROLLERS = ("dvpld", "fvpld", "ann")
UNITS = ("left", "right")
# which of the eight readings (6 IR, 2 light) each task's controllers see
SENSORS = {"oa": (0, 1, 2, 3, 4, 5), "lf": (6, 7), "oalf": (0, 1, 2, 3, 4, 5, 6, 7)}
KIND_CODE = {"dvpld": 0, "fvpld": 1, "ann": 2}


class NavController:
    """One controller kind for one task: architecture (or ANN), genome spec, input encoding."""

    def __init__(self, task: str, kind: str, cfg: NavConfig, arch: str | Architecture | None = None,
                 hidden: tuple[int, ...] | None = None) -> None:
        if task not in TASKS:
            raise VpldError(field="--task", value=task, expected=" | ".join(TASKS))
        if kind not in CONTROLLERS:
            raise VpldError(field="--controller", value=kind, expected=" | ".join(CONTROLLERS))
        self.task = task
        self.kind = kind
        self.cfg = cfg
        self.sensors = np.array(SENSORS[task], dtype=np.int64)
        n = len(SENSORS[task])
        self.arch: Architecture | None = None
        self.ann: ANN | None = None
        self.hidden: tuple[int, ...] | None = None
        if kind != "ann" and hidden is not None:
            raise VpldError(field="--hidden", value="-".join(map(str, hidden)),
                            expected="no --hidden with a VPLD controller (only --controller ann has hidden layers)")
        if kind == "ann":
            if arch is not None:
                raise VpldError(field="--arch", value=str(arch), expected="no architecture for the ANN controller")
            h = tuple(cfg.ann_hidden if hidden is None else hidden)
            if not h or any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1 for v in h):
                raise VpldError(field="--hidden", value=str(hidden), expected="positive hidden-layer sizes, e.g. 16 or 16-16")
            self.hidden = tuple(int(v) for v in h)
            self.n_inputs = 2 + n
            self.nets = {u: ANN(self.n_inputs, (*self.hidden, 1), "tanh", name=u) for u in UNITS}
            self.ann = self.nets["left"]
            spec = None
            for u in UNITS:
                part = self.nets[u].spec(crossover="fab-two-part")
                spec = part if spec is None else spec + part
            self.spec = spec
        else:
            want_dt = "digital" if kind == "dvpld" else "float"
            a = arch if isinstance(arch, Architecture) else resolve(arch or f"nav2wd-{task}-{kind[0]}")
            self.n_inputs = 2 + (4 * n if kind == "dvpld" else n)
            want_out = 4 if kind == "dvpld" else 1
            if a.datatype != want_dt or a.inputs != self.n_inputs or a.outputs != want_out:
                raise VpldError(
                    source=a.source, field="architecture", value=a.name,
                    expected=f"a {want_dt} VPLD with {self.n_inputs} inputs and {want_out} output(s) for {kind} {task}",
                )
            if a.muxes > 4 or a.table.arity > 4:
                raise VpldError(source=a.source, field="muxes", value=a.muxes, expected="at most 4 (FEs of 4 variables)")
            self.arch = a
            self.spec = GenomeSpec.for_vpld(a, "left", "fab-two-part") + GenomeSpec.for_vpld(a, "right", "fab-two-part")
        self.offsets = dict(zip(self.spec.names, self.spec._offsets))

    @property
    def name(self) -> str:
        what = self.arch.name if self.arch is not None else f"ann {self.ann}"
        return f"{self.task} {self.kind} ({what})"

    @property
    def mutation_rate(self) -> float:
        return self.cfg.mutation_rate[self.task]

    def encode(self, readings: np.ndarray) -> np.ndarray:
        """Readings [M, 8] -> controller inputs [M, n_inputs] (uint8 bits or float64)."""
        r = np.asarray(readings, dtype=np.float64)[:, self.sensors]
        M = r.shape[0]
        if self.kind == "dvpld":
            x = np.zeros((M, self.n_inputs), dtype=np.uint8)
            x[:, 1] = 1
            for k in range(4):  # table 4-16: bit k is reading > k / 4
                x[:, 2 + k :: 4] = r > 0.25 * k
            return x
        x = np.empty((M, self.n_inputs), dtype=np.float64)
        x[:, 0] = 0.0
        x[:, 1] = 1.0
        x[:, 2:] = r
        return x

    def meta(self) -> dict:
        d = {"task": "nav2wd", "nav_task": self.task, "controller": self.kind, "spec": self.spec.fingerprint,
             "genes": self.spec.n_genes, "search_space_log10": round(self.spec.search_space_log10, 3)}
        if self.arch is not None:
            d.update(arch=self.arch.name, arch_hash=self.arch.hash, cbs_bits_per_unit=self.arch.cbs_bits)
        else:
            d.update(ann=str(self.ann), hidden=list(self.hidden))
        return d


def make_controller(task: str, kind: str, cfg: NavConfig, arch: str | None = None,
                    hidden: tuple[int, ...] | None = None) -> NavController:
    return NavController(task, kind, cfg, arch, hidden)
