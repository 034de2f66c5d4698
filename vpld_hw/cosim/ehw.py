"""The ``ehw-sim`` Evaluator: the generated EHW, simulated, through its bus.

Two bus masters, one protocol. Either way the board driver's own protocol code
(:class:`vpld_hw.driver.vpld.VpldProtocol`) makes the bus transactions; what
differs is who clocks them through the slave:

* ``master="fast"`` (the default): the driver runs here, in the caller's
  process, over :class:`vpld_hw.cosim.bfm.BfmBus`, and each batch it yields (a
  whole generation: CBS writes, commits, input writes, output reads) goes in
  one exchange to a C++ bus master compiled into the Verilator model
  (:mod:`vpld_hw.cosim.bfm`), which executes it clock by clock with the
  handshakes and cycle timing of the cocotb masters. No Python runs per clock.
* ``master="cocotb"``: the per-clock cocotb masters of
  :mod:`vpld_hw.cosim.drivers` (ours, or cocotbext-axi's ``driver="axi-lite"``),
  with the simulator as a server, as follows.

Both give the same read data, responses and simulated clock counts
(tests/test_cosim_fast.py holds them to it).

How a blocking caller reaches the cocotb simulator. cocotb owns the simulator
process: the design only advances while cocotb coroutines await clock edges,
and a cocotb test cannot be called like a function. The two ways out are
(a) running the GA *inside* the cocotb test, with blocking code bridged to the
simulator (``cocotb.bridge`` / ``cocotb.resume``), or (b) the simulator as a
server the GA talks to. We use (b), over a loopback socket
(``multiprocessing.connection``: framing, pickling and an auth key for free):

* the GA, the task simulations and the CLI stay ordinary Python in their own
  process; nothing about them changes with the backend, which is the point of
  the Evaluator protocol, and a crash in the simulator is an error, not a dead
  evolution;
* it is the shape of the real deployment: a host talking to an FPGA over a
  link, one request per batch, so the per-request round trip is measured, not
  imagined;
* one simulator serves a whole evolution (one Verilator process, one reset),
  so the CBS and input registers carry over between requests as on the board
  and the driver's write caching works as it would there.

The cost is one pickled round trip per batch (tens of microseconds), small
against the simulated bus transactions of a batch. The fast path keeps the
same shape (one harness process per evaluator, registers carried over).

Every request records what it cost (:attr:`EhwSimEvaluator.calls`): bus reads
and writes, waited and simulated clock cycles, commits, the simulator's wall
and CPU time and the round trip's; the timing model consumes these counts.
"""

from __future__ import annotations

import os
import secrets
import shutil
import tempfile
import threading
import time
from dataclasses import asdict, dataclass
from multiprocessing.connection import Client, Listener
from pathlib import Path
from typing import Any

import numpy as np

from ..arch import Architecture
from ..errors import VpldError
from ..driver.evaluator import DRIVER_CALLS, DriverEvaluator

BUS_DRIVERS = ("axi", "axi-lite", "avalon", "pio", "uart")
# Who clocks the bus transactions: the C++ bus master inside the Verilator model
# (fast, the default) or the per-clock cocotb masters.
MASTERS = ("fast", "cocotb")
MASTER_ENV = "VPLD_HW_EHW_MASTER"  # the default master when none is given
# The default model when none is given: "bus" (the generated top level), or
# "all" (the multi-bus model; the test suite sets it so every test shares one
# C++ build per architecture).
MODEL_ENV = "VPLD_HW_EHW_MODEL"
TB_SERVER = "vpld_hw.cosim.tb_server"


def resolve_master(master: str | None, driver: str | None = None) -> str:
    """``master`` checked; None: cocotb for cocotbext-axi's ``axi-lite`` driver (a cocotb master), else
    ``$VPLD_HW_EHW_MASTER`` or ``fast``."""
    if master is None:
        master = "cocotb" if driver in ("axi-lite", "uart") else os.environ.get(MASTER_ENV) or "fast"
    if master not in MASTERS:
        raise VpldError(field="master", value=master, expected=" | ".join(MASTERS))
    if master == "fast" and driver == "uart":
        raise VpldError("the UART link is simulated under cocotb (the host's UartBus over a serial line)",
                        field="master", value=master, expected="cocotb with the uart bus")
    if master == "fast" and driver == "axi-lite":
        raise VpldError("cocotbext-axi's AXI-Lite master is a cocotb master", field="driver", value=driver,
                        expected="axi with the fast master, or master cocotb")
    return master


@dataclass
class EhwCost:
    """What one request cost: the counts the timing model needs, and the real time."""

    backend: str
    bus: str
    configs: int
    vectors: int
    bus_reads: int
    bus_writes: int
    waited_clocks: int
    cycles: int
    commits: int
    sim_wall_s: float
    sim_cpu_s: float  # CPU time of the simulator process: steadier than wall time on a shared machine
    wall_s: float
    frames: int = 0  # the uart bus: frames, and bytes on the line each way (escapes and ENDs included)
    bytes_out: int = 0
    bytes_in: int = 0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class CostLog(list):
    """The :class:`EhwCost` of every request, with running sums: ``totals()`` is asked after every
    generation of an evolution, so it must not add up the whole list each time."""

    KEYS = ("configs", "vectors", "bus_reads", "bus_writes", "waited_clocks", "cycles", "commits",
            "sim_wall_s", "sim_cpu_s", "wall_s", "frames", "bytes_out", "bytes_in")

    def __init__(self) -> None:
        super().__init__()
        self._sums, self._n = dict.fromkeys(self.KEYS, 0), 0

    def append(self, cost: EhwCost) -> None:
        super().append(cost)
        if self._n == len(self) - 1:
            for k in self.KEYS:
                self._sums[k] += getattr(cost, k)
            self._n += 1

    def _changed(self, *args: Any) -> Any:  # any other change: add them up again when asked
        self._n = -1

    def clear(self) -> None:
        super().clear()
        self._sums, self._n = dict.fromkeys(self.KEYS, 0), 0

    def __delitem__(self, key: Any) -> None:
        super().__delitem__(key)
        self._changed()

    def __setitem__(self, key: Any, value: Any) -> None:
        super().__setitem__(key, value)
        self._changed()

    def __iadd__(self, other: Any) -> "CostLog":
        super().__iadd__(other)
        self._changed()
        return self

    def pop(self, *args: Any) -> Any:
        self._changed()
        return super().pop(*args)

    def extend(self, items: Any) -> None:
        super().extend(items)
        self._changed()

    def insert(self, i: Any, item: Any) -> None:
        super().insert(i, item)
        self._changed()

    def remove(self, item: Any) -> None:
        super().remove(item)
        self._changed()

    def sums(self) -> dict[str, Any]:
        if self._n != len(self):  # changed other than by append: add it up again
            self._sums = {k: sum(getattr(c, k) for c in self) for k in self.KEYS}
            self._n = len(self)
        return dict(self._sums)


class EhwSimEvaluator(DriverEvaluator):
    """Evaluator protocol over the co-simulated EHW (``backend = "ehw-sim"``).

    ``bus``: which generated top level (axi, avalon, pio, uart); ``master``: ``"fast"``
    (the C++ bus master inside the Verilator model, the default) or
    ``"cocotb"`` (the per-clock cocotb masters); ``driver``: which cocotb master
    drives it (for ``axi``: ``"axi"``, our AXI3 master, or ``"axi-lite"``,
    cocotbext-axi's AXI-Lite master, which implies ``master="cocotb"``).
    ``model="all"`` runs on the one Verilator model holding every bus's EHW
    (vpld_hw.gen.top.MultiBusEHW), which the tests use to check every bus with
    one C++ build per architecture. Float architectures take and return floats,
    rounded through the architecture's Q format exactly as
    :class:`vpld_hw.backends.FixedFloatEvaluator` does; :meth:`evaluate_codes`
    takes the codes themselves. ``timeout``: wall-clock seconds one batch may
    take on the fast path before its harness (:attr:`harness`, a
    :class:`vpld_hw.cosim.bfm.BfmProcess`) is killed (a VpldError).
    """

    backend = "ehw-sim"

    def __init__(self, arch: Architecture, *, bus: str = "axi", driver: str | None = None,
                 fault: Any = None, model: str | None = None, master: str | None = None,
                 start_timeout: float = 600.0, timeout: float | None = None) -> None:
        from .runner import ALL_BUSES

        driver = driver or bus
        if driver not in BUS_DRIVERS or (bus == "axi") != driver.startswith("axi") or (
            bus != "axi" and driver != bus
        ):
            raise VpldError(field="driver", value=driver, expected=f"a master for the {bus} bus ({', '.join(BUS_DRIVERS)})")
        self.master = resolve_master(master, driver)
        self.arch, self.bus_kind, self.driver = arch, bus, driver
        self.calls = CostLog()
        self._conn = None
        self._thread: threading.Thread | None = None
        self._fast = None
        self.harness = None  # the fast path's BfmProcess
        self._run_dir = None
        t0 = time.perf_counter()
        if bus == "uart":  # not in the multi-bus model: its own top level
            if model == ALL_BUSES:
                raise VpldError("the multi-bus model has no UART bridge", field="model", value=model,
                                expected="'bus' with the uart bus")
            model = "bus"
        model = model or os.environ.get(MODEL_ENV, "bus")
        if model not in ("bus", ALL_BUSES):
            raise VpldError(field="model", value=model, expected=f"'bus' (the generated top level) or '{ALL_BUSES}'")
        self.model = model
        if self.master == "fast":
            from .bfm import BATCH_TIMEOUT, build_bfm

            self.build = build_bfm(arch, bus if model == "bus" else ALL_BUSES, fault=fault)
            self.build_seconds = time.perf_counter() - t0
            self._start_fast(min(start_timeout, 60.0), timeout or BATCH_TIMEOUT)
        else:
            from .runner import UART_SIM_BAUD, build

            if bus == "uart":  # a fast link (8 clocks per bit): the bytes on the line are what costs
                from ..gen.regmap import uart_link

                self.build = build(arch, bus, fault=fault, uart=uart_link(UART_SIM_BAUD))
            else:
                self.build = build(arch, bus if model == "bus" else ALL_BUSES, fault=fault)
            self.build_seconds = time.perf_counter() - t0
            self._start(start_timeout)

    # ------------------------------------------------------------------ the fast path
    def _start_fast(self, start_timeout: float, timeout: float) -> None:
        from ..driver.vpld import VpldDriver
        from .bfm import BfmBus, BfmProcess

        self.harness = BfmProcess(self.build, start_timeout=start_timeout, timeout=timeout)
        self._bus = BfmBus(self.harness, self.bus_kind)
        self._fast = VpldDriver(self._bus, self.build.regmap_for(self.bus_kind), backend="ehw-sim")
        try:
            self.identity = self._fast.check_identity()
        except BaseException:
            self.close()
            raise
        self._bus.reset_counts()

    def _fast_run(self, fn, *args: Any) -> tuple[Any, dict]:
        bus, drv = self._bus, self._fast
        before, commits = bus.counts(), drv.commits
        cpu0, wall0 = bus.sim_cpu_s, bus.sim_wall_s
        value = fn(*args)
        after = bus.counts()
        cost = {k: after[k] - before[k] for k in after}
        cost.update(commits=drv.commits - commits, sim_wall_s=bus.sim_wall_s - wall0, sim_cpu_s=bus.sim_cpu_s - cpu0)
        drv.calls.clear()
        return value, cost

    # ------------------------------------------------------------------ the cocotb simulator
    def _start(self, timeout: float) -> None:
        from cocotb_tools.runner import get_runner

        from ..toolchain import verilator_env

        key = secrets.token_bytes(16)
        listener = Listener(("127.0.0.1", 0), authkey=key)
        address = listener.address
        host, port = address
        connected = threading.Event()
        self._run_dir = Path(tempfile.mkdtemp(prefix="vpld-ehw-sim-"))
        self._log = self._run_dir / "sim.log"
        self._failure: BaseException | None = None
        env = {
            **verilator_env(),
            "VPLD_SIM_ADDR": f"{host}:{port}",
            "VPLD_SIM_KEY": key.hex(),
            "VPLD_SIM_DRIVER": self.driver,
            "VPLD_SIM_REGMAP": str(self.build.regmap_path(self.bus_kind)),
        }

        def run() -> None:
            try:
                get_runner("verilator").test(
                    test_module=TB_SERVER,
                    hdl_toplevel=self.build.module,
                    hdl_toplevel_lang="verilog",
                    build_dir=self.build.sim_dir,
                    test_dir=self._run_dir,
                    extra_env=env,
                    results_xml=str(self._run_dir / "results.xml"),
                    log_file=self._log,
                )
            except BaseException as err:  # reported by the waiting side
                self._failure = err
            finally:
                if not connected.is_set():  # never connected: unblock accept()
                    try:
                        Client(address, authkey=key).close()
                    except OSError:
                        pass

        self._thread = threading.Thread(target=run, name=f"ehw-sim {self.arch.name}", daemon=True)
        self._thread.start()
        t0 = time.perf_counter()
        try:
            conn = listener.accept()
            connected.set()
        finally:
            listener.close()
        if not self._thread.is_alive() and not conn.poll(0):
            conn.close()
            raise VpldError(f"the simulator did not start: {self._failure}\n{self._log_tail()}",
                            field="ehw-sim", value=self.build.module)
        if not conn.poll(timeout - (time.perf_counter() - t0)):
            conn.close()
            raise VpldError(f"the simulator did not answer within {timeout:.0f} s", field="ehw-sim",
                            value=self.build.module)
        self._conn = conn
        status, value, _ = self._recv()
        self.identity = value

    def _log_tail(self) -> str:
        try:
            return self._log.read_text()[-3000:]
        except OSError:
            return ""

    def _recv(self) -> tuple:
        try:
            msg = self._conn.recv()
        except (EOFError, OSError):
            self._conn = None
            raise VpldError(f"the simulator went away\n{self._log_tail()}", field="ehw-sim",
                            value=self.build.module) from None
        if msg[0] == "error":
            raise VpldError(f"the simulated EHW answered {msg[1]}: {msg[2]}", field="ehw-sim",
                            value=self.build.module)
        return msg

    def _request(self, kind: str, configs: np.ndarray, x: np.ndarray, vectors: int | None = None) -> np.ndarray:
        t0 = time.perf_counter()
        if self._fast is not None:
            fn = self._fast.evaluate if kind == "evaluate" else self._fast.evaluate_grouped
            value, cost = self._fast_run(fn, configs, x)
        else:
            if self._conn is None:
                raise VpldError("the simulator is closed", field="ehw-sim", value=self.build.module)
            self._conn.send((kind, configs, x))
            _, value, cost = self._recv()
        P = configs.shape[0]
        N = x.shape[0] if vectors is None else vectors
        self.calls.append(EhwCost(
            self.backend, self.driver, P, N, cost["reads"], cost["writes"], cost["waited_clocks"],
            cost["cycles"], cost["commits"], cost["sim_wall_s"], cost["sim_cpu_s"], time.perf_counter() - t0,
            cost.get("frames", 0), cost.get("bytes_out", 0), cost.get("bytes_in", 0),
        ))
        return value

    def close(self) -> None:
        if getattr(self, "_fast", None) is not None:
            self._fast = None
            self.harness.close()
        if getattr(self, "_conn", None) is not None:
            try:
                self._conn.send(("close",))
                self._conn.recv()
            except (EOFError, OSError):
                pass
            self._conn.close()
            self._conn = None
        if getattr(self, "_thread", None) is not None:
            self._thread.join(timeout=60)
            self._thread = None
        if getattr(self, "_run_dir", None) is not None:
            shutil.rmtree(self._run_dir, ignore_errors=True)
            self._run_dir = None

    def __del__(self) -> None:  # a forgotten close() must not leave a simulator running
        try:
            self.close()
        except Exception:
            pass

    def call(self, name: str, *args: Any) -> Any:
        """One operation of the board driver on the simulated EHW: ``check_identity``,
        ``write_cbs(cbs)``, ``commit()``, ``write_inputs(x)``, ``read_outputs()``,
        ``evaluate_one(cbs, x)`` (raw codes, as :class:`vpld_hw.driver.vpld.VpldDriver` takes them)."""
        if self._fast is not None:
            if name not in DRIVER_CALLS:
                raise VpldError(field="call", value=name, expected=" | ".join(DRIVER_CALLS))
            return getattr(self._fast, name)(*args)
        if self._conn is None:
            raise VpldError("the simulator is closed", field="ehw-sim", value=self.build.module)
        self._conn.send(("call", name, args))
        return self._recv()[1]

    def totals(self) -> dict[str, Any]:
        """Sum of every request's cost so far (of :attr:`calls`, which a caller may clear)."""
        out: dict[str, Any] = self.calls.sums()
        out.update(requests=len(self.calls), backend=self.backend, bus=self.bus_kind, driver=self.driver,
                   master=self.master)
        return out


__all__ = ["BUS_DRIVERS", "MASTERS", "MASTER_ENV", "EhwCost", "EhwSimEvaluator", "resolve_master"]
