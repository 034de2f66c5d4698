"""The register-level VPLD driver against the fake register file, DevMemBus on a file,
and the standalone (board) copy of the driver files."""

from __future__ import annotations

import asyncio
import json
import shutil
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

import vpld_hw as V
from vpld_hw.driver import bus as busmod
from vpld_hw.driver.bus import BusError, DriverError, Read, Wait, Write
from vpld_hw.driver.devmem import DevMemBus
from vpld_hw.driver.fake import AsyncFakeBus, FakeRegisterFile, reference_evaluator
from vpld_hw.driver.vpld import AsyncVpldDriver, IdentityError, VpldDriver
from vpld_hw.errors import VpldError
from vpld_hw.gen import regmap

DRIVER_DIR = Path(busmod.__file__).resolve().parent
MASK32 = 0xFFFF_FFFF

# digital 1-word I/O, multi-word I/O (35 in, 78 out), deep pipeline, fixed point (Q4.11)
ARCHS = ["hexapod-5-5", "charrec-d-52-78", "hexapod-8-8-8-8-5", "nav2wd-oa-d", "nav2wd-lf-f", "melanoma-f-16-3"]


def setup(name: str, bus: str = "axi", **options):
    arch = V.resolve(name)
    rm = regmap.build(arch, bus).to_json()
    ref = reference_evaluator(arch)
    fake = FakeRegisterFile(rm, ref.evaluate)
    return arch, rm, ref, fake, VpldDriver(fake, rm, arch=arch, **options)


def random_inputs(arch, n: int, rng) -> np.ndarray:
    if arch.hardware.fixed:
        w = arch.hardware.word_bits
        x = rng.integers(-(1 << (w - 1)), 1 << (w - 1), size=(n, arch.inputs))
        x[0, :] = -(1 << (w - 1))  # the extreme codes exercise sign extension
        x[1, :] = (1 << (w - 1)) - 1
        return x
    return rng.integers(0, 2, size=(n, arch.inputs))


def hw_configs(arch, p: int, rng) -> np.ndarray:
    """Random configurations including out-of-range codes (any value the field's bits hold)."""
    return rng.integers(0, arch.field_capacity, size=(p, *arch.field_capacity.shape)).astype(np.int32)


# ---------------------------------------------------------------------- equivalence with the soft model


@pytest.mark.parametrize("bus", ["axi", "avalon", "pio"])
@pytest.mark.parametrize("name", ARCHS)
def test_driver_over_fake_equals_software(name, bus):
    arch, rm, ref, _fake, drv = setup(name, bus)
    rng = np.random.default_rng(zlib.crc32(f"{name}-{bus}".encode()))
    assert set(drv.check_identity()) == ({"ARCH_HASH"} if bus == "pio" else set(rm_id(rm)))
    configs = np.concatenate([V.random_population(arch, 3, rng), hw_configs(arch, 3, rng)])
    x = random_inputs(arch, 7, rng)
    got = drv.evaluate(configs, x)
    want = ref.evaluate(configs, x)
    assert got.dtype == want.dtype and got.shape == (6, 7, arch.outputs)
    np.testing.assert_array_equal(got, want)
    # one configuration, one vector, through the other entry points
    np.testing.assert_array_equal(drv.evaluate_one(V.CBS.from_flat(arch, configs[0]), x[2]), want[0, 2])
    drv.write_cbs(configs[4])
    drv.commit()
    drv.write_inputs(x[5])
    np.testing.assert_array_equal(drv.read_outputs(), want[4, 5])


def rm_id(rm):
    return [r["name"] for r in rm["registers"] if r["group"] == "id"]


def test_async_driver_runs_the_same_code():
    arch, rm, ref, fake, _ = setup("nav2wd-oa-d")
    drv = AsyncVpldDriver(AsyncFakeBus(fake), rm)
    rng = np.random.default_rng(1)
    configs, x = hw_configs(arch, 4, rng), random_inputs(arch, 5, rng)

    async def go():
        await drv.check_identity()
        return await drv.evaluate(configs, x)

    np.testing.assert_array_equal(asyncio.run(go()), ref.evaluate(configs, x))
    assert drv.backend == "ehw-sim" and drv.calls[-1].commits == 4


def test_evaluator_protocol():
    arch, *_, drv = setup("hexapod-5-5")
    assert isinstance(drv, V.Evaluator) and drv.backend == "ehw-board" and drv.arch is arch
    one = drv.evaluate(V.random_population(arch, 1, np.random.default_rng(0))[0], np.zeros((2, 16)))
    assert one.shape == (1, 2, 5)


# ---------------------------------------------------------------------- identity


def test_refuses_another_architecture():
    # the map of hexapod-5-5, the hardware of hexapod-10-5
    other = V.resolve("hexapod-10-5")
    fake = FakeRegisterFile(regmap.build(other).to_json(), reference_evaluator(other).evaluate)
    drv = VpldDriver(fake, regmap.build(V.resolve("hexapod-5-5")).to_json())
    with pytest.raises(IdentityError) as err:
        drv.check_identity()
    e = err.value
    assert e.field == "ARCH_HASH" and e.value == other.hw_hash32
    assert f"0x{other.hw_hash32:08X}" in str(e) and f"0x{V.resolve('hexapod-5-5').hw_hash32:08X}" in str(e)
    assert "another architecture" in str(e)


@pytest.mark.parametrize(
    "register, value, hint",
    [("MAGIC", 0xDEADBEEF, "no VPLD component"), ("CBS_BITS", 191, "another length"), ("VERSION", 2 << 16, "version")],
)
def test_refuses_wrong_identification(register, value, hint):
    arch = V.resolve("hexapod-5-5")
    rm = regmap.build(arch).to_json()
    hw = json.loads(json.dumps(rm))
    next(r for r in hw["registers"] if r["name"] == register)["reset"] = value
    drv = VpldDriver(FakeRegisterFile(hw, reference_evaluator(arch).evaluate), rm)
    with pytest.raises(IdentityError, match=hint) as err:
        drv.check_identity()
    assert err.value.field == register and err.value.value == value
    assert f"0x{value:08X}" in str(err.value)


def test_later_minor_version_is_accepted():
    arch = V.resolve("hexapod-5-5")
    rm = regmap.build(arch).to_json()
    hw = json.loads(json.dumps(rm))
    next(r for r in hw["registers"] if r["name"] == "VERSION")["reset"] = (1 << 16) | 3
    VpldDriver(FakeRegisterFile(hw, reference_evaluator(arch).evaluate), rm).check_identity()


def test_pio_refuses_wrong_hash():
    a, b = V.resolve("nav2wd-lf-f"), V.resolve("nav2wd-oa-f")
    fake = FakeRegisterFile(regmap.build(b, "pio").to_json(), reference_evaluator(b).evaluate)
    with pytest.raises(IdentityError, match="ARCH_HASH"):
        VpldDriver(fake, regmap.build(a, "pio").to_json()).check_identity()


def test_bad_register_map():
    rm = regmap.build(V.resolve("hexapod-5-5")).to_json()
    with pytest.raises(DriverError, match="format"):
        VpldDriver(FakeRegisterFile(rm, None), {**rm, "format": "x"})
    with pytest.raises(DriverError, match="version"):
        VpldDriver(FakeRegisterFile(rm, None), {**rm, "version": [2, 0]})
    with pytest.raises(DriverError, match="hw_hash"):
        VpldDriver(FakeRegisterFile(rm, None), rm, arch=V.resolve("hexapod-10-5"))


# ---------------------------------------------------------------------- register semantics of the fake


def test_bus_errors():
    _arch, rm, _ref, fake, _drv = setup("hexapod-5-5")
    out0 = rm["windows"]["out"]["base"]
    cases = [
        (lambda: fake.read32(0x2C), 0x2C, "decerr", "read"),  # a gap in the map
        (lambda: fake.read32(rm["span"]), rm["span"], "decerr", "read"),  # beyond the window
        (lambda: fake.write32(0x2C, 1), 0x2C, "decerr", "write"),
        (lambda: fake.write32(0x00, 1), 0x00, "slverr", "write"),  # MAGIC is read-only
        (lambda: fake.write32(0x24, 5), 0x24, "slverr", "write"),  # COMMITS
        (lambda: fake.write32(out0, 1), out0, "slverr", "write"),  # OUT0
        (lambda: fake.read32(0x06), 0x06, "slverr", "read"),  # unaligned
        (lambda: fake.write32(0x42, 1), 0x42, "slverr", "write"),
    ]
    for call, offset, response, op in cases:
        with pytest.raises(BusError) as err:
            call()
        assert (err.value.offset, err.value.response, err.value.op) == (offset, response, op)
        assert f"0x{offset:03X}" in str(err.value) and response in str(err.value)
    assert fake.transact_read(0x2C) == (0, "decerr") and fake.transact_read(0x06) == (0, "slverr")
    assert fake.read32(0x00) == regmap.MAGIC and fake.commits == 0  # nothing changed
    assert fake.read32(0x20) == 0  # CONTROL reads 0
    assert isinstance(err.value, VpldError)  # one error type for the CLI


def test_shadow_cbs_and_commit():
    arch, rm, ref, fake, drv = setup("hexapod-5-5")
    rng = np.random.default_rng(2)
    a, b = V.random_population(arch, 2, rng)
    x = random_inputs(arch, 1, rng)[0]
    drv.evaluate_one(a, x)
    ya = ref.evaluate(a, x[None])[0, 0]
    yb = ref.evaluate(b, x[None])[0, 0]
    assert not np.array_equal(ya, yb)
    drv.write_cbs(b)  # shadow only
    assert fake.shadow == V.CBS.from_flat(arch, b).words() and fake.live == V.CBS.from_flat(arch, a).words()
    np.testing.assert_array_equal(drv.read_outputs(), ya)
    cbs0 = rm["windows"]["cbs"]["base"]
    assert fake.read32(cbs0) == V.CBS.from_flat(arch, b).words()[0]  # reads return the shadow
    commits = fake.read32(0x24)
    drv.commit()
    assert fake.read32(0x24) == commits + 1
    np.testing.assert_array_equal(drv.read_outputs(), yb)


def test_byte_strobes_and_control():
    _arch, rm, _ref, fake, _drv = setup("hexapod-5-5")
    cbs0 = rm["windows"]["cbs"]["base"]
    fake.write32(cbs0, 0x11223344)
    fake.write32(cbs0, 0xAABBCCDD, strobe=0b0101)
    assert fake.read32(cbs0) == 0x11BB33DD
    fake.write32(cbs0 + 20, MASK32)  # CBS5 holds 190 - 160 = 30 bits
    assert fake.read32(cbs0 + 20) == (1 << 30) - 1
    in0 = rm["windows"]["in"]["base"]
    fake.write32(in0, MASK32)
    assert fake.read32(in0) == 0xFFFF  # 16 inputs
    fake.write32(0x20, 1, strobe=0b1110)  # byte 0 not enabled: no commit
    fake.write32(0x20, 2)  # bit 0 clear: no commit
    assert fake.commits == 0
    fake.write32(0x20, 1)
    fake.write32(0x20, 1)  # AXI: every write of 1 commits
    assert fake.commits == 2 and fake.live == fake.shadow


def test_commits_counter_wraps_and_is_verified():
    _arch, rm, ref, fake, drv = setup("hexapod-5-5")
    fake.commits = MASK32
    drv.commit()
    assert fake.commits == 0
    drv.commit()

    class Broken(FakeRegisterFile):
        def _commit(self):  # a register block that ignores commits
            pass

    broken = Broken(rm, ref.evaluate)
    with pytest.raises(DriverError, match="did not take effect") as err:
        VpldDriver(broken, rm).commit()
    assert err.value.field == "COMMITS"


def test_pio_semantics():
    _arch, rm, _ref, fake, drv = setup("nav2wd-lf-f", "pio")
    ctl = rm["registers"][1]
    assert ctl["name"] == "CONTROL" and ctl["offset"] == 0x10
    fake.write32(0x10, 1)
    fake.write32(0x10, 1)  # still high: no edge
    assert fake.commits == 1
    fake.write32(0x10, 0)
    fake.write32(0x10, 1)
    assert fake.commits == 2
    in0 = rm["windows"]["in"]["base"]
    fake.write32(in0, 0xAAAA_8001, strobe=0b0001)  # PIO cores have no byte enables
    assert fake.values[in0] == 0x8001  # a 16-bit core holds the low 16 bits
    assert fake.read32(in0) == 0  # write-only: an output PIO core does not read back
    assert fake.transact_read(in0 + 4) == (0, "decerr")  # the core's direction register: not ours
    # the driver's commit: a rising edge, low first when the level is unknown
    fake.trace = []
    fake.write32(0x10, 1)
    drv.commit()
    drv.commit()
    writes = [(op[1], op[2]) for op in fake.trace if op[0] == "write"]
    assert writes[1:] == [(0x10, 0), (0x10, 1), (0x10, 0), (0x10, 1), (0x10, 0)]
    assert fake.commits == 4


def test_fixed_point_registers_sign_extend():
    _arch, rm, _ref, fake, _drv = setup("nav2wd-lf-f", "axi")
    in0 = rm["windows"]["in"]["base"]
    fake.write32(in0, (-3) & MASK32)
    assert fake.read32(in0) == (-3) & MASK32  # 16-bit register, read sign-extended
    fake.write32(in0, 0x0000_8000)
    assert fake.read32(in0) == 0xFFFF_8000
    np.testing.assert_array_equal(fake.input_vector()[:1], [-32768])


# ---------------------------------------------------------------------- costs and caching


def test_counts_recorded():
    arch, _rm, _ref, fake, drv = setup("charrec-d-52-78", cache=False)
    rng = np.random.default_rng(3)
    P, N = 3, 4
    drv.evaluate(V.random_population(arch, P, rng), random_inputs(arch, N, rng))
    c = drv.calls[-1]
    n_in, n_out, n_cbs = 2, 3, -(-arch.cbs_bits // 32)
    assert (c.configs, c.vectors, c.commits, c.backend) == (P, N, P, "ehw-board")
    assert c.bus_writes == P * (n_cbs + 1 + N * n_in)
    assert c.bus_reads == 1 + P * (1 + N * n_out)  # COMMITS once before, then after each commit
    assert c.waited_clocks == P * N * arch.latency
    assert c.wall_s > 0 and fake.counts()["reads"] == c.bus_reads and c.as_dict()["bus_writes"] == c.bus_writes


def test_cache_skips_redundant_transactions():
    arch, _rm, ref, _fake, drv = setup("hexapod-5-5")
    rng = np.random.default_rng(4)
    cfg = V.random_population(arch, 1, rng)
    x = random_inputs(arch, 3, rng)
    first = drv.evaluate(cfg, x)
    again = drv.evaluate(cfg, x[:1])  # same live CBS: no CBS write, no commit
    np.testing.assert_array_equal(again[0, 0], first[0, 0])
    assert drv.calls[-1].commits == 0 and drv.calls[-1].bus_writes == 1  # only the input word changed back
    # a changed configuration writes only the CBS words that differ
    other = cfg.copy()
    other[0, 0, 0] = (other[0, 0, 0] + 1) % 16
    drv.evaluate(other, x[:1])
    assert drv.calls[-1].bus_writes == 2 and drv.calls[-1].commits == 1  # CBS0 + CONTROL
    np.testing.assert_array_equal(drv.evaluate(other, x), ref.evaluate(other, x))
    # after an error the driver forgets what it believed and rewrites everything
    def failing():  # any driver operation that hits a bus error
        yield [Read(0x2C)]

    with pytest.raises(BusError):
        drv._run(failing())
    drv.evaluate(other, x[:1])
    assert drv.calls[-1].bus_writes == 1 + 6 + 1  # input, all CBS words, CONTROL


def test_wait_ops_reach_the_bus():
    arch, _rm, _ref, fake, drv = setup("hexapod-8-8-8-8-5")
    cfg = V.random_population(arch, 2, np.random.default_rng(5))
    drv.evaluate(cfg, np.eye(16)[:3])
    assert drv.calls[-1].waited_clocks == 2 * 3 * 5  # latency 5, before the outputs of each new vector
    drv.evaluate(cfg, np.zeros((3, 16)))
    assert drv.calls[-1].waited_clocks == 2 * 5  # after each commit; unchanged inputs need no wait
    assert fake.execute([Write(0x40, 1), Wait(2), Read(0x40)]) == [None, None, 1]


# ---------------------------------------------------------------------- validation


def test_input_and_config_validation():
    arch, _rm, _ref, fake, drv = setup("hexapod-5-5")
    cfg = V.random_population(arch, 1, np.random.default_rng(6))
    x = np.zeros((2, 16), dtype=int)
    x[1, 3] = 2
    with pytest.raises(VpldError, match=r"inputs\[1\]\[3\] = 2.*0 or 1"):
        drv.evaluate(cfg, x)
    with pytest.raises(VpldError, match=r"inputs.shape = \(2, 15\).*\[N, 16\]"):
        drv.evaluate(cfg, np.zeros((2, 15)))
    bad = cfg.copy()
    bad[0, 7, 4] = 32  # FE field of 5 bits
    with pytest.raises(VpldError, match=r"configs\[0\]\[7\]\[4\] = 32.*0\.\.31"):
        drv.evaluate(bad, x[:1])
    with pytest.raises(VpldError, match="configs.shape"):
        drv.evaluate(cfg[:, :9], x[:1])
    with pytest.raises(VpldError, match=r"cbs\[5\]"):
        drv.write_cbs([0] * 5 + [1 << 30])  # CBS5 has 30 bits
    with pytest.raises(VpldError, match="another architecture"):
        drv.write_cbs(V.CBS.random(V.resolve("hexapod-10-5"), np.random.default_rng(0)))
    with pytest.raises(VpldError, match="value"):
        fake.write32(0x40, 1 << 32)
    farch, _frm, _fref, _ffake, fdrv = setup("nav2wd-lf-f")
    with pytest.raises(VpldError, match=r"inputs\[0\]\[2\] = 32768.*-32768\.\.32767"):
        fdrv.evaluate(V.random_population(farch, 1, np.random.default_rng(0)), [[0, 0, 32768, 0]])
    with pytest.raises(VpldError, match="integer codes"):
        fdrv.evaluate(V.random_population(farch, 1, np.random.default_rng(0)), [[0, 0, 0.5, 0]])


def test_write_cbs_forms_agree():
    arch, _rm, _ref, fake, drv = setup("example-8-5")
    cbs = V.CBS.random(arch, np.random.default_rng(7))
    for form in (cbs, cbs.words(), cbs.pack(), cbs.flat):
        fake.reset()
        drv.invalidate()
        drv.write_cbs(form)
        assert fake.shadow == cbs.words()


# ---------------------------------------------------------------------- DevMemBus on a regular file


def memory_file(path: Path, size: int, words: dict[int, int] | None = None) -> Path:
    data = bytearray(size)
    for addr, value in (words or {}).items():
        struct.pack_into("<I", data, addr, value)
    path.write_bytes(bytes(data))
    return path


def test_devmem_bus_on_a_file(tmp_path):
    base = 0x1000 + 0x40  # not page aligned: the bus maps the page and offsets into it
    mem = memory_file(tmp_path / "mem", 0x3000)
    with DevMemBus(base, 0x100, path=str(mem)) as bus:
        bus.write32(0x08, 0x12345678)
        bus.write32(0xFC, MASK32)
        assert bus.read32(0x08) == 0x12345678 and bus.read32(0xFC) == MASK32
        with pytest.raises(BusError) as err:
            bus.read32(0x0A)
        assert err.value.response == "slverr" and "unaligned" in str(err.value)
        with pytest.raises(BusError) as err:
            bus.write32(0x100, 0)
        assert err.value.response == "decerr"
        with pytest.raises(BusError, match="strobe"):
            bus.write32(0x08, 0, strobe=0b0011)
        assert bus.counts() == {"reads": 3, "writes": 4, "waited_clocks": 0}
    raw = mem.read_bytes()
    assert struct.unpack_from("<I", raw, base + 0x08)[0] == 0x12345678
    assert raw[base + 0x100 : base + 0x104] == bytes(4)  # nothing written outside the window
    with pytest.raises(DriverError, match="closed"):
        bus.read32(0)


def test_devmem_bus_open_errors(tmp_path):
    with pytest.raises(DriverError, match="/dev/mem exists on the board") as err:
        DevMemBus(0xFF200000, 0x100, path=str(tmp_path / "no-such-mem"))
    assert isinstance(err.value, VpldError)
    small = memory_file(tmp_path / "small", 0x100)
    with pytest.raises(DriverError, match="too small"):
        DevMemBus(0x1000, 0x100, path=str(small))
    with pytest.raises(DriverError, match="aligned"):
        DevMemBus(0x1002, 0x100, path=str(small))
    locked = memory_file(tmp_path / "locked", 0x2000)
    locked.chmod(0)
    try:
        if not _can_open(locked):
            with pytest.raises(DriverError, match="needs root"):
                DevMemBus(0x0, 0x100, path=str(locked))
    finally:
        locked.chmod(0o600)


def _can_open(path: Path) -> bool:
    try:
        path.open("r+b").close()
        return True
    except PermissionError:
        return False


def id_words(rm: dict, base: int) -> dict[int, int]:
    return {base + r["offset"]: r["reset"] for r in rm["registers"] if r["group"] == "id"}


def test_driver_over_devmem_file_identity(tmp_path):
    rm = regmap.build(V.resolve("hexapod-5-5")).to_json()
    mem = memory_file(tmp_path / "mem", 0x2000, id_words(rm, 0x1000))
    with DevMemBus(0x1000, rm["span"], path=str(mem)) as bus:
        drv = VpldDriver(bus, rm)
        assert drv.check_identity()["ARCH_HASH"] == V.resolve("hexapod-5-5").hw_hash32
        with pytest.raises(DriverError, match="COMMITS"):  # plain memory does not count commits
            drv.commit()


# ---------------------------------------------------------------------- the standalone board copy


BLOCKER = """
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('amaranth', 'numba', 'vpld_hw', 'cocotb'):
            raise ImportError('blocked on the board: ' + name)
        return None
sys.meta_path.insert(0, _Block())
"""


def test_board_files_need_only_stdlib_and_numpy(tmp_path):
    board = tmp_path / "board"
    board.mkdir()
    for f in ("bus.py", "vpld.py", "devmem.py"):
        shutil.copy(DRIVER_DIR / f, board / f)
    rm = regmap.build(V.resolve("hexapod-5-5")).to_json()
    (board / "regmap.json").write_text(json.dumps(rm))
    mem = memory_file(tmp_path / "mem", 0x2000, id_words(rm, 0x1000))
    cbs = V.CBS.random(V.resolve("hexapod-5-5"), np.random.default_rng(0))
    (board / "cbs.json").write_text(json.dumps(cbs.to_packed_json()))
    code = BLOCKER + f"""
import json, runpy
sys.path.insert(0, {str(board)!r})
import bus, devmem, vpld
assert issubclass(vpld.IdentityError, ValueError)
common = ['--regmap', {str(board / 'regmap.json')!r}, '--base', '0x1000', '--mem', {str(mem)!r}]
assert vpld.main(common + ['check']) == 0
assert vpld.main(common + ['poke', 'IN0', '0xBEEF']) == 0
assert vpld.main(common + ['peek', '0x40']) == 0
assert vpld.main(common + ['run', '--cbs', {str(board / 'cbs.json')!r}, '--inputs', '1,0,1,0,1,0,1,0,1,0,1,0,1,0,1,0']) == 2
bad = [m for m in ('amaranth', 'numba', 'vpld_hw', 'cocotb') if m in sys.modules]
assert not bad, bad
sys.argv = ['vpld.py', '--help']
try:
    runpy.run_path({str(board / 'vpld.py')!r}, run_name='__main__')
except SystemExit as e:
    assert e.code == 0
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=board, timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    check = json.loads(lines[0])
    assert check["ok"] and check["registers"]["MAGIC"] == f"0x{regmap.MAGIC:08X}"
    assert lines[1] == "0x0000BEEF"
    assert "COMMITS" in res.stderr and "did not take effect" in res.stderr  # the run stops at the commit
    assert "/dev/mem" in res.stdout  # the --help text
    # and what was poked is in the "board memory" at base + IN0
    assert struct.unpack_from("<I", mem.read_bytes(), 0x1040)[0] == 0xBEEF


def test_open_board_on_a_file(tmp_path):
    from vpld_hw.driver import open_board

    arch = V.resolve("nav2wd-lf-f")
    rm = regmap.build(arch, "pio").to_json()
    mem = memory_file(tmp_path / "mem", 0x3000, id_words(rm, 0x2000))
    drv = open_board(arch, bus="pio", base=0x1000, offset=0x1000, path=str(mem))
    assert drv.arch is arch and drv.backend == "ehw-board" and drv.bus.reads == 1  # PIO: ARCH_HASH only
    drv.bus.close()
    with pytest.raises(IdentityError, match="MAGIC"):
        open_board(arch, base=0x1000, offset=0x1000, path=str(mem))  # the AXI map expects MAGIC there


def test_malformed_map_is_a_driver_error():
    rm = regmap.build(V.resolve("hexapod-5-5")).to_json()
    broken = {**rm, "registers": [{"name": "CONTROL"}]}
    with pytest.raises(DriverError, match="malformed register map"):
        VpldDriver(FakeRegisterFile(rm, None), broken)
