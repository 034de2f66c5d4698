"""The Evaluator over the board driver: what the co-simulated EHW (``ehw-sim``) and the real one
(``ehw-board``) share.

Both hand the driver (:class:`vpld_hw.driver.vpld.VpldDriver`) checked configurations and
integer input codes and get integer output codes back; the subclass says how a request reaches
the hardware (:meth:`DriverEvaluator._request`). Float architectures take and return floats,
rounded through the architecture's Q format exactly as
:class:`vpld_hw.backends.FixedFloatEvaluator` does, so a task sees the same numbers from the
hardware as from ``soft-fixed``.

* :class:`DriverEvaluator` -- the shared Evaluator methods (``evaluate``, ``evaluate_codes``,
  ``evaluate_grouped``, ``evaluate_pairs``);
* :class:`BoardEvaluator` -- ``backend = "ehw-board"``: a real board over its UART link
  (:class:`vpld_hw.driver.uart.UartBus`, a ULX3S built by ``vpld-hw gen --platform ulx3s-85f
  --bus uart --build``) or the DE10-Nano's ``/dev/mem`` window
  (:class:`vpld_hw.driver.devmem.DevMemBus`, run on the board's ARM);
  :func:`open_board_evaluator` opens one with its identity checked.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..arch import Architecture
from ..cbs import check_configs
from ..errors import VpldError
from ..evaluator import check_inputs

__all__ = ["DRIVER_CALLS", "BoardEvaluator", "DriverEvaluator", "open_board_evaluator"]

# the board driver's operations a caller may run one by one (raw codes, as VpldDriver takes them)
# a bus's counts under the names of the co-simulation's costs
COST_NAMES = {"reads": "bus_reads", "writes": "bus_writes"}
DRIVER_CALLS = ("check_identity", "write_cbs", "commit", "write_inputs", "read_outputs", "evaluate_one")


class DriverEvaluator:
    """The Evaluator protocol over a driver-speaking EHW; a subclass sets ``arch`` and ``bus_kind``
    and implements :meth:`_request`."""

    arch: Architecture
    bus_kind: str

    def _request(self, kind: str, configs: np.ndarray, x: np.ndarray, vectors: int | None = None) -> np.ndarray:
        """``kind`` "evaluate" (configs [P, ...] x codes [N, inputs]) or "grouped" (codes [P, V,
        inputs]) -> output codes; ``vectors``: V for "grouped"."""
        raise NotImplementedError

    def _configs(self, configs: Any) -> np.ndarray:
        cfg = check_configs(self.arch, configs, strict=False)
        return (cfg[None] if cfg.ndim == 2 else cfg).astype(np.int64)

    def _codes(self, inputs: Any) -> np.ndarray:
        x = check_inputs(self.arch, inputs)
        if self.arch.datatype == "float":
            from ..fixed import to_fixed

            return to_fixed(x, self.arch.hardware).astype(np.int64)
        return x

    def _decode(self, y: np.ndarray) -> np.ndarray:
        if self.arch.datatype == "float":
            from ..fixed import from_fixed

            return from_fixed(y, self.arch.hardware)
        return y.astype(np.uint8)

    def evaluate(self, configs: Any, inputs: Any) -> np.ndarray:
        """configs [P, n_fabs, muxes+1], inputs [N, inputs] -> outputs [P, N, outputs]."""
        return self._decode(self._request("evaluate", self._configs(configs), self._codes(inputs)))

    def evaluate_codes(self, configs: Any, codes: Any) -> np.ndarray:
        """As :meth:`evaluate` with integer input codes in, integer output codes out (fixed point)."""
        from ..fixed import FixedVPLD

        x = FixedVPLD(self.arch).check_codes(codes) if self.arch.hardware.fixed else check_inputs(self.arch, codes)
        return self._request("evaluate", self._configs(configs), x)

    def evaluate_grouped(self, configs: Any, inputs: Any, *, codes: bool = False) -> np.ndarray:
        """Configuration p on its own vectors: [P, ...] x [P, V, inputs] -> [P, V, outputs].

        ``codes``: integer input and output codes (fixed point) instead of floats.
        """
        cfg = self._configs(configs)
        x = np.asarray(inputs)
        if x.ndim != 3 or x.shape[0] != cfg.shape[0]:
            raise VpldError(field="inputs.shape", value=tuple(x.shape),
                            expected=f"[{cfg.shape[0]}, V, {self.arch.inputs}] (vectors per configuration)")
        P, V = x.shape[:2]
        flat = x.reshape(P * V, -1)
        if codes and self.arch.hardware.fixed:
            from ..fixed import FixedVPLD

            flat = FixedVPLD(self.arch).check_codes(flat)
        else:
            flat = self._codes(flat)
        y = self._request("grouped", cfg, flat.reshape(P, V, -1), vectors=V)
        return y if codes else self._decode(y)

    def evaluate_pairs(self, configs: Any, inputs: Any) -> np.ndarray:
        """Configuration p on input vector p: [P, ...] x [P, inputs] -> [P, outputs] (closed loop)."""
        x = np.asarray(inputs)
        if x.ndim != 2:
            raise VpldError(field="inputs.shape", value=tuple(x.shape), expected=f"[P, {self.arch.inputs}]")
        return self.evaluate_grouped(configs, x[:, None])[:, 0]

    def close(self) -> None:
        pass

    def __enter__(self) -> DriverEvaluator:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class BoardEvaluator(DriverEvaluator):
    """``backend = "ehw-board"``: the EHW on a real board, through the board driver over ``bus``.

    ``driver``: a :class:`~vpld_hw.driver.vpld.VpldDriver` on the board's bus (its identity
    already checked). Every request's cost (bus reads and writes, commits, link bytes, seconds) is
    in :attr:`calls`; :meth:`totals` sums them."""

    backend = "ehw-board"
    master = None  # no co-simulation path to record (cli.common.ehw_meta)

    def __init__(self, arch: Architecture, driver: Any, *, bus: str, identity: dict | None = None) -> None:
        self.arch, self.driver, self.bus_kind = arch, driver, bus
        self.identity = identity or {}
        self.calls: list[dict[str, Any]] = []

    def _request(self, kind: str, configs: np.ndarray, x: np.ndarray, vectors: int | None = None) -> np.ndarray:
        bus = self.driver.bus
        before, commits, t0 = bus.counts(), self.driver.commits, time.perf_counter()
        fn = self.driver.evaluate if kind == "evaluate" else self.driver.evaluate_grouped
        value = fn(configs, x)
        after = bus.counts()
        # named as the co-simulation's costs (vpld_hw.cosim.ehw.EhwCost), which the GA's ledger reads
        cost: dict[str, Any] = {COST_NAMES.get(k, k): after[k] - before.get(k, 0) for k in after}
        cost.update(configs=int(configs.shape[0]), vectors=int(x.shape[0] if vectors is None else vectors),
                    commits=self.driver.commits - commits, wall_s=time.perf_counter() - t0)
        self.driver.calls.clear()
        self.calls.append(cost)
        return value

    def call(self, name: str, *args: Any) -> Any:
        """One operation of the board driver (``check_identity``, ``write_cbs``, ``commit``, ...)."""
        if name not in DRIVER_CALLS:
            raise VpldError(field="call", value=name, expected=" | ".join(DRIVER_CALLS))
        return getattr(self.driver, name)(*args)

    def totals(self) -> dict[str, Any]:
        """Sum of every request's cost so far."""
        out: dict[str, Any] = {}
        for c in self.calls:
            for k, v in c.items():
                out[k] = out.get(k, 0) + v
        out.update(requests=len(self.calls), backend=self.backend, bus=self.bus_kind)
        return out

    def close(self) -> None:
        bus = getattr(self, "driver", None) and self.driver.bus
        if bus is not None:
            self.driver = None
            bus.close()


def open_board_evaluator(arch: Architecture, *, bus: str = "uart", port: str | None = None, baud: int | None = None,
                         offset: int | None = None, timeout: float | None = None,
                         serial_port: Any = None) -> BoardEvaluator:
    """The ``ehw-board`` Evaluator for ``arch``, its identity checked (an IdentityError names what differs).

    ``bus="uart"``: the board behind a serial port (``port``, e.g. /dev/ttyUSB0, at ``baud``;
    ``serial_port``: an already open pyserial-like port instead). ``bus`` axi, avalon or pio:
    the DE10-Nano's lightweight bridge through ``/dev/mem`` (run on the board as root; ``offset``:
    the component's offset in the bridge window, default the generated system's)."""
    from ..gen.regmap import BUSES, SERIAL_BUSES, build, uart_link
    from .vpld import VpldDriver

    if bus in SERIAL_BUSES:
        from .uart import UartBus, open_serial

        if port is None and serial_port is None:
            raise VpldError("the ehw-board backend on the uart bus talks to the board through a serial port",
                            field="--port", value=None, expected="the board's serial device (e.g. /dev/ttyUSB0)")
        if offset is not None:
            raise VpldError("--offset places the component on the DE10-Nano's bridge", field="--offset",
                            value=offset, expected="no --offset with --bus uart")
        link = uart_link(baud)
        rm = build(arch, bus, uart=link).to_json()
        sp = serial_port if serial_port is not None else open_serial(port, link["baud"])
        try:
            drv = VpldDriver(UartBus(sp, baud=link["baud"], limits=rm.get("uart"), timeout=timeout), rm, arch=arch,
                             backend="ehw-board")
        except BaseException:
            getattr(sp, "close", lambda: None)()
            raise
    elif bus in BUSES:
        if port is not None or baud is not None:
            field, value = ("--port", port) if port is not None else ("--baud", baud)
            raise VpldError(f"{field} sets the UART link", field=field, value=value, expected="--bus uart too")
        import platform

        if not platform.machine().startswith(("arm", "aarch64")):  # 0xFF200000 is the Cyclone V HPS's bridge
            raise VpldError(f"the {bus} bus is reached through /dev/mem on the DE10-Nano's ARM; this machine is "
                            f"{platform.machine()}", field="--port", value=None,
                            expected="a board's serial device with --bus uart (or run on the DE10-Nano)")
        from ..gen.quartus import load_board
        from .devmem import DevMemBus

        board = load_board("de10-nano")
        off = board.component_base if offset is None else offset
        rm = build(arch, bus).to_json()
        drv = VpldDriver(DevMemBus(int(board.hps["lw_bridge_base"]) + off, rm["span"]), rm, arch=arch,
                         backend="ehw-board")
    else:
        raise VpldError(field="--bus", value=bus, expected=" | ".join(BUSES + SERIAL_BUSES))
    try:
        identity = drv.check_identity()
        drv.bus.reset_counts()
    except BaseException:
        drv.bus.close()
        raise
    return BoardEvaluator(arch, drv, bus=bus, identity=identity)
