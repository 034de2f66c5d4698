// Bus-functional model: the co-simulation's bus master inside the simulation.
//
// Verilated together with a generated EHW top level (one bus, or the multi-bus
// model with all three), this program is the fast path of the ehw-sim backend
// and of `vpld-hw cosim check` (vpld_hw.cosim.bfm starts it and talks to it).
// It is handed whole batches of bus operations (what the board driver's
// sans-I/O protocol code yields: CBS writes, commits, input writes, output
// reads, waits) and executes them clock by clock through the AXI3, Avalon-MM or
// PIO slave with exactly the handshakes and the cycle timing of the per-clock
// cocotb masters of vpld_hw/cosim/drivers.py:
//
//   * a master reads VALID/READY as the clock edge sampled them (the outputs
//     settled before the edge) and the inputs it then sets take effect for the
//     next edge; here: clk low, eval, sample, clk high, eval, decide;
//   * AXI: AW and the first W beat presented together, W beats as WREADY takes
//     them, then B at the edge where BVALID is high; AR, then each R beat at an
//     edge where RVALID is high; BREADY and RREADY always high. In driver mode
//     runs of full-strobe writes to consecutive words go as one INCR burst of up
//     to 16 beats, never across a 4 KB boundary (MasterBus.execute's rule);
//   * Avalon-MM: the command held until an edge with WAITREQUEST low, then the
//     answer at the edge with READDATAVALID / WRITERESPONSEVALID;
//   * PIO: each register of the PIO map is a slice of a conduit; a write sets the
//     slice and lets one clock pass, a read takes the value the next edge sampled;
//     an offset the map lacks answers DECERR, a read-only one SLVERR (no clock);
//   * a handshake that does not complete within the timeout (clocks) is reported.
//
// Usage: bfm [WAVE]   (WAVE: write a waveform, traced builds only)
// Frames on stdin / stdout, little-endian 32-bit words:
//   ready (out, once, after the reset): "BFMR", version, bus mask (1 axi, 2 avalon, 4 pio)
//   request (in):  "BFMQ", kind (1 batch, 2 quit), flags (1 driver mode), bus (0 axi, 1 avalon,
//                  2 pio), timeout, n_ops, n_values, n_data, then n_ops op codes (bytes, padded to a
//                  multiple of 4), n_values operand words (each op's operands in turn), n_data words
//   answer (out):  "BFMA", status (0 ok, 1 error response, 2 handshake timeout, 3 bad request),
//                  n_done, fail_index, fail_resp, fail_len, timeout_signal, n_words,
//                  u64 cycles, f64 cpu seconds, f64 wall seconds, then n_words result words
// Ops and their operands: 1 READ {offset}, 2 WRITE {offset, value, strobe}, 3 WAIT {clocks},
//      4 BURST_WRITE {addr, beats, id | burst << 12 | size << 14 | strobe << 17} (beats from the data),
//      5 BURST_READ {addr, beats, id | burst << 12 | size << 14} (AXI only). The operands are the
//      fields of the driver's Read / Write / Wait tuples in order, so the caller packs them as they are.
// Driver mode: stop at the first response that is not OKAY; results: the data of every read.
// Script mode: every op runs; results per op: cycles, n, then n words (READ: data, resp;
// WRITE / BURST_WRITE: resp, id; BURST_READ: data, resp, id, last per beat; WAIT: none).

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <vector>
#include <unistd.h>

#include "verilated.h"
#include "bfm_top.h"  // Top, BFM_AXI, BFM_AVALON, BFM_PIO, BFM_TRACE, the PIO map
#if BFM_TRACE == 1
#include "verilated_fst_c.h"
typedef VerilatedFstC Tracer;
#elif BFM_TRACE == 2
#include "verilated_vcd_c.h"
typedef VerilatedVcdC Tracer;
#endif

enum { OP_READ = 1, OP_WRITE = 2, OP_WAIT = 3, OP_BURST_WRITE = 4, OP_BURST_READ = 5 };
enum { ST_OK = 0, ST_RESP = 1, ST_TIMEOUT = 2, ST_BAD = 3 };
enum { BUS_AXI = 0, BUS_AVALON = 1, BUS_PIO = 2 };
// what did not complete (names in vpld_hw.cosim.bfm.TIMEOUT_SIGNALS)
enum { T_AWREADY = 1, T_WREADY, T_BVALID, T_ARREADY, T_RVALID, T_WAITREQUEST, T_WRESPVALID, T_RDATAVALID };
static const uint32_t MAGIC_READY = 0x524d4642, MAGIC_REQ = 0x514d4642, MAGIC_ANS = 0x414d4642;  // BFMR, BFMQ, BFMA
static const uint32_t VERSION = 1;

// Port access for every width Verilator uses.
static inline void put(CData& p, const uint32_t* w) { p = (CData)w[0]; }
static inline void put(SData& p, const uint32_t* w) { p = (SData)w[0]; }
static inline void put(IData& p, const uint32_t* w) { p = w[0]; }
static inline void put(QData& p, const uint32_t* w) { p = (QData)w[0] | ((QData)w[1] << 32); }
template <std::size_t N>
static inline void put(VlWide<N>& p, const uint32_t* w) {
    for (std::size_t i = 0; i < N; ++i) p[i] = w[i];
}
static inline void get(const CData& p, uint32_t* w) { w[0] = p; }
static inline void get(const SData& p, uint32_t* w) { w[0] = p; }
static inline void get(const IData& p, uint32_t* w) { w[0] = p; }
static inline void get(const QData& p, uint32_t* w) { w[0] = (uint32_t)p; w[1] = (uint32_t)(p >> 32); }
template <std::size_t N>
static inline void get(const VlWide<N>& p, uint32_t* w) {
    for (std::size_t i = 0; i < N; ++i) w[i] = p[i];
}

static void die(const char* what) {
    std::fprintf(stderr, "bfm: %s\n", what);
    std::exit(2);
}

static bool read_exact(void* dst, size_t n) {
    char* p = static_cast<char*>(dst);
    while (n) {
        ssize_t r = ::read(0, p, n);
        if (r <= 0) return false;
        p += r;
        n -= (size_t)r;
    }
    return true;
}

static void write_all(const void* src, size_t n) {
    const char* p = static_cast<const char*>(src);
    while (n) {
        ssize_t r = ::write(1, p, n);
        if (r <= 0) die("cannot write the answer (the caller went away)");
        p += r;
        n -= (size_t)r;
    }
}

static double cpu_now() {
    timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

struct Timeout {
    uint32_t signal;
};

static Top* top;
static uint64_t cycles = 0;
#if BFM_TRACE
static Tracer* tracer = nullptr;
static uint64_t sim_time = 0;
#endif
static uint32_t timeout_clocks = 200;

// One clock: the inputs set since the last edge settle (clk low), the caller's
// sample() reads what this edge samples, then the edge.
template <typename F>
static inline void clock(F sample) {
    top->clk = 0;
    top->eval();
#if BFM_TRACE
    if (tracer) tracer->dump(sim_time);
#endif
    sample();
    top->clk = 1;
    top->eval();
#if BFM_TRACE
    if (tracer) tracer->dump(sim_time + 10);
    sim_time += 20;
#endif
    ++cycles;
}

static inline void idle_clocks(uint64_t n) {
    for (uint64_t i = 0; i < n; ++i) clock([] {});
}

struct Answer {  // one transaction's answer
    uint32_t resp = 0, id = 0;
};

// ----------------------------------------------------------------------------- AXI3
#if BFM_AXI
struct AxiSample {
    bool awready, wready, bvalid, arready, rvalid, rlast;
    uint32_t bresp, bid, rdata, rresp, rid;
};
static AxiSample as;
static inline void axi_clock() {
    clock([] {
        as.awready = top->s_axi_awready;
        as.wready = top->s_axi_wready;
        as.bvalid = top->s_axi_bvalid;
        as.bresp = top->s_axi_bresp;
        as.bid = top->s_axi_bid;
        as.arready = top->s_axi_arready;
        as.rvalid = top->s_axi_rvalid;
        as.rdata = top->s_axi_rdata;
        as.rresp = top->s_axi_rresp;
        as.rid = top->s_axi_rid;
        as.rlast = top->s_axi_rlast;
    });
}

static void axi_init() {
    top->s_axi_awvalid = 0;
    top->s_axi_wvalid = 0;
    top->s_axi_arvalid = 0;
    top->s_axi_bready = 1;  // a response is taken at the edge it is valid
    top->s_axi_rready = 1;
}

static Answer axi_write(uint32_t addr, const uint32_t* data, uint32_t n, uint32_t strb, uint32_t id,
                        uint32_t burst, uint32_t size) {
    top->s_axi_awid = id;
    top->s_axi_awaddr = addr;
    top->s_axi_awlen = n - 1;
    top->s_axi_awsize = size;
    top->s_axi_awburst = burst;
    top->s_axi_awvalid = 1;
    auto beat_out = [&](uint32_t i) {
        top->s_axi_wid = id;
        top->s_axi_wdata = data[i];
        top->s_axi_wstrb = strb;
        top->s_axi_wlast = i == n - 1;
        top->s_axi_wvalid = 1;
    };
    beat_out(0);
    bool aw_done = false;
    uint32_t beat = 0;
    const uint64_t limit = (uint64_t)timeout_clocks * (1 + n);
    bool done = false;
    for (uint64_t t = 0; t < limit; ++t) {
        axi_clock();
        const bool took_w = as.wready;  // a slave may take W before, with or after AW
        if (!aw_done && as.awready) {
            aw_done = true;
            top->s_axi_awvalid = 0;
        }
        if (took_w) {
            if (++beat == n) {
                top->s_axi_wvalid = 0;
                done = true;
                break;
            }
            beat_out(beat);
        }
    }
    if (!done) throw Timeout{aw_done ? (uint32_t)T_WREADY : (uint32_t)T_AWREADY};
    for (uint32_t t = 0; t < timeout_clocks; ++t) {
        axi_clock();
        if (as.bvalid) return Answer{as.bresp, as.bid};
    }
    throw Timeout{T_BVALID};
}

// beats -> out (data, resp, id, last per beat)
static void axi_read(uint32_t addr, uint32_t n, uint32_t id, uint32_t burst, uint32_t size, uint32_t* out) {
    top->s_axi_arid = id;
    top->s_axi_araddr = addr;
    top->s_axi_arlen = n - 1;
    top->s_axi_arsize = size;
    top->s_axi_arburst = burst;
    top->s_axi_arvalid = 1;
    uint32_t t = 0;
    for (;; ++t) {
        if (t == timeout_clocks) throw Timeout{T_ARREADY};
        axi_clock();
        if (as.arready) break;
    }
    top->s_axi_arvalid = 0;
    for (uint32_t b = 0; b < n; ++b) {
        for (t = 0;; ++t) {
            if (t == timeout_clocks) throw Timeout{T_RVALID};
            axi_clock();
            if (as.rvalid) break;
        }
        out[4 * b] = as.rdata;
        out[4 * b + 1] = as.rresp;
        out[4 * b + 2] = as.rid;
        out[4 * b + 3] = as.rlast;
    }
}
#endif

// ----------------------------------------------------------------------------- Avalon-MM
#if BFM_AVALON
struct AvalonSample {
    bool waitrequest, readdatavalid, writeresponsevalid;
    uint32_t readdata, response;
};
static AvalonSample vs;
static inline void avalon_clock() {
    clock([] {
        vs.waitrequest = top->s_avalon_waitrequest;
        vs.readdatavalid = top->s_avalon_readdatavalid;
        vs.writeresponsevalid = top->s_avalon_writeresponsevalid;
        vs.readdata = top->s_avalon_readdata;
        vs.response = top->s_avalon_response;
    });
}

static void avalon_init() {
    top->s_avalon_read = 0;
    top->s_avalon_write = 0;
}

static Answer avalon_command(uint32_t addr, bool write, uint32_t data, uint32_t strb, uint32_t* rdata) {
    top->s_avalon_address = addr >> 2;
    top->s_avalon_byteenable = strb;
    top->s_avalon_writedata = data;
    if (write)
        top->s_avalon_write = 1;
    else
        top->s_avalon_read = 1;
    uint32_t t = 0;
    for (;; ++t) {  // the command is taken at the edge where waitrequest is low
        if (t == timeout_clocks) throw Timeout{T_WAITREQUEST};
        avalon_clock();
        if (!vs.waitrequest) break;
    }
    if (write)
        top->s_avalon_write = 0;
    else
        top->s_avalon_read = 0;
    for (t = 0;; ++t) {
        if (t == timeout_clocks) throw Timeout{write ? (uint32_t)T_WRESPVALID : (uint32_t)T_RDATAVALID};
        avalon_clock();
        if (write ? vs.writeresponsevalid : vs.readdatavalid) break;
    }
    if (rdata) *rdata = vs.readdata;
    return Answer{vs.response, 0};
}
#endif

// ----------------------------------------------------------------------------- PIO conduits
#if BFM_PIO
enum { P_ID = 0, P_COMMIT = 1, P_X = 2, P_Y = 3, P_CBS = 4 };
static uint32_t pio_commit_w[1], pio_x_w[PIO_X_WORDS], pio_cbs_w[PIO_CBS_WORDS];
static uint32_t pio_tmp[PIO_MAX_WORDS];

static const PioReg* pio_reg(uint32_t offset) {
    for (unsigned i = 0; i < PIO_NREGS; ++i)
        if (PIO_REGS[i].offset == offset) return &PIO_REGS[i];
    return nullptr;
}

// Bits [lsb, lsb + width) of a conduit mirror (width <= 32) set to value.
static void set_slice(uint32_t* w, unsigned lsb, unsigned width, uint32_t value) {
    for (unsigned b = 0; b < width;) {
        unsigned word = (lsb + b) / 32, s = (lsb + b) % 32;
        unsigned n = 32 - s < width - b ? 32 - s : width - b;
        uint32_t mask = (n == 32 ? 0xffffffffu : ((1u << n) - 1u)) << s;
        uint32_t bits = (uint32_t)(((uint64_t)value >> b) << s);
        w[word] = (w[word] & ~mask) | (bits & mask);
        b += n;
    }
}

static uint32_t get_slice(const uint32_t* w, unsigned lsb, unsigned width) {
    uint32_t v = 0;
    for (unsigned b = 0; b < width;) {
        unsigned word = (lsb + b) / 32, s = (lsb + b) % 32;
        unsigned n = 32 - s < width - b ? 32 - s : width - b;
        uint32_t mask = n == 32 ? 0xffffffffu : ((1u << n) - 1u);
        v |= ((w[word] >> s) & mask) << b;
        b += n;
    }
    return v;
}

static Answer pio_write(uint32_t offset, uint32_t value) {
    const PioReg* r = pio_reg(offset);
    if (!r) return Answer{3, 0};                // decerr: nothing at this offset
    if (r->access == PIO_RO) return Answer{2, 0};  // slverr
    switch (r->port) {
        case P_COMMIT: set_slice(pio_commit_w, r->lsb, r->width, value); put(top->pio_commit, pio_commit_w); break;
        case P_X: set_slice(pio_x_w, r->lsb, r->width, value); put(top->pio_x, pio_x_w); break;
        case P_CBS: set_slice(pio_cbs_w, r->lsb, r->width, value); put(top->pio_cbs, pio_cbs_w); break;
        default: return Answer{2, 0};
    }
    clock([] {});  // one clock per PIO access
    return Answer{0, 0};
}

static Answer pio_read(uint32_t offset, uint32_t* data) {
    const PioReg* r = pio_reg(offset);
    *data = 0;
    if (!r) return Answer{3, 0};
    if (r->access == PIO_WO) return Answer{2, 0};
    const unsigned port = r->port;
    clock([port] {  // the value this edge samples
        switch (port) {
            case P_ID: get(top->pio_id, pio_tmp); break;
            case P_COMMIT: get(top->pio_commit, pio_tmp); break;
            case P_X: get(top->pio_x, pio_tmp); break;
            case P_Y: get(top->pio_y, pio_tmp); break;
            default: get(top->pio_cbs, pio_tmp); break;
        }
    });
    *data = get_slice(pio_tmp, r->lsb, r->width);
    return Answer{0, 0};
}
#endif

// ----------------------------------------------------------------------------- one bus, one access
static Answer do_read(uint32_t bus, uint32_t offset, uint32_t* data) {
    switch (bus) {
#if BFM_AXI
        case BUS_AXI: {
            uint32_t beat[4];
            axi_read(offset, 1, 0, 1, 2, beat);
            *data = beat[0];
            return Answer{beat[1], beat[2]};
        }
#endif
#if BFM_AVALON
        case BUS_AVALON: return avalon_command(offset, false, 0, 0xF, data);
#endif
#if BFM_PIO
        case BUS_PIO: return pio_read(offset, data);
#endif
        default: die("bus not in this model");
    }
    return Answer{};
}

static Answer do_write(uint32_t bus, uint32_t offset, uint32_t value, uint32_t strobe) {
    switch (bus) {
#if BFM_AXI
        case BUS_AXI: return axi_write(offset, &value, 1, strobe, 0, 1, 2);
#endif
#if BFM_AVALON
        case BUS_AVALON: return avalon_command(offset, true, value, strobe, nullptr);
#endif
#if BFM_PIO
        case BUS_PIO: return pio_write(offset, value);  // PIO cores have no byte enables
#endif
        default: die("bus not in this model");
    }
    return Answer{};
}

struct Op {
    uint32_t code, a, b, c;
};

struct Result {
    uint32_t status = ST_OK, n_done = 0, fail_index = 0, fail_resp = 0, fail_len = 0, signal = 0;
};

// Driver mode: what VpldProtocol yields, as the cocotb MasterBus / PioBus run it.
static void run_driver(uint32_t bus, const std::vector<Op>& ops, std::vector<uint32_t>& out, Result& res) {
    const size_t n = ops.size();
    size_t i = 0;
    try {
        while (i < n) {
            const Op& op = ops[i];
#if BFM_AXI
            if (bus == BUS_AXI && op.code == OP_WRITE && op.c == 0xF) {
                size_t j = i + 1;
                while (j < n && j - i < 16 && ops[j].code == OP_WRITE && ops[j].c == 0xF &&
                       ops[j].a == ops[j - 1].a + 4 && (ops[j].a & 0xFFF))
                    ++j;
                if (j - i > 1) {  // one INCR burst, answered with its worst beat's response
                    uint32_t data[16];
                    for (size_t k = i; k < j; ++k) data[k - i] = ops[k].b;
                    Answer a = axi_write(op.a, data, (uint32_t)(j - i), 0xF, 0, 1, 2);
                    if (a.resp != 0) {
                        res.status = ST_RESP;
                        res.fail_index = (uint32_t)i;
                        res.fail_resp = a.resp;
                        res.fail_len = (uint32_t)(j - i);
                        res.n_done = (uint32_t)j;
                        return;
                    }
                    i = j;
                    continue;
                }
            }
#endif
            Answer a;
            if (op.code == OP_READ) {
                uint32_t data;
                a = do_read(bus, op.a, &data);
                if (a.resp == 0) out.push_back(data);
            } else if (op.code == OP_WRITE) {
                a = do_write(bus, op.a, op.b, op.c);
            } else if (op.code == OP_WAIT) {
                idle_clocks(op.a);
            } else {
                res.status = ST_BAD;
                res.fail_index = (uint32_t)i;
                res.n_done = (uint32_t)i;
                return;
            }
            if (a.resp != 0) {
                res.status = ST_RESP;
                res.fail_index = (uint32_t)i;
                res.fail_resp = a.resp;
                res.fail_len = 1;
                res.n_done = (uint32_t)(i + 1);
                return;
            }
            ++i;
        }
    } catch (const Timeout& t) {
        res.status = ST_TIMEOUT;
        res.signal = t.signal;
        res.fail_index = (uint32_t)i;
        res.n_done = (uint32_t)i;
        return;
    }
    res.n_done = (uint32_t)n;
}

// Script mode: every op, and what the hardware answered to each (the directed bus tests' shape).
static void run_script(uint32_t bus, const std::vector<Op>& ops, const std::vector<uint32_t>& data,
                       std::vector<uint32_t>& out, Result& res) {
    size_t pool = 0;
    for (size_t i = 0; i < ops.size(); ++i) {
        const Op& op = ops[i];
        const uint64_t c0 = cycles;
        const size_t head = out.size();
        out.push_back(0);
        out.push_back(0);
        try {
            if (op.code == OP_READ) {
                uint32_t d;
                Answer a = do_read(bus, op.a, &d);
                out.push_back(d);
                out.push_back(a.resp);
            } else if (op.code == OP_WRITE) {
                Answer a = do_write(bus, op.a, op.b, op.c);
                out.push_back(a.resp);
                out.push_back(a.id);
            } else if (op.code == OP_WAIT) {
                idle_clocks(op.a);
#if BFM_AXI
            } else if ((op.code == OP_BURST_WRITE || op.code == OP_BURST_READ) && bus == BUS_AXI && op.b >= 1 &&
                       op.b <= 16) {
                const uint32_t id = op.c & 0xFFF, burst = (op.c >> 12) & 3, size = (op.c >> 14) & 7;
                if (op.code == OP_BURST_WRITE) {
                    if (pool + op.b > data.size()) throw Timeout{0};
                    Answer a = axi_write(op.a, &data[pool], op.b, (op.c >> 17) & 0xF, id, burst, size);
                    pool += op.b;
                    out.push_back(a.resp);
                    out.push_back(a.id);
                } else {
                    uint32_t beats[64];
                    axi_read(op.a, op.b, id, burst, size, beats);
                    out.insert(out.end(), beats, beats + 4 * op.b);
                }
#endif
            } else {
                res.status = ST_BAD;
                res.fail_index = (uint32_t)i;
                out.resize(head);
                res.n_done = (uint32_t)i;
                return;
            }
        } catch (const Timeout& t) {
            out.resize(head);
            res.status = t.signal ? ST_TIMEOUT : ST_BAD;
            res.signal = t.signal;
            res.fail_index = (uint32_t)i;
            res.n_done = (uint32_t)i;
            return;
        }
        out[head] = (uint32_t)(cycles - c0);
        out[head + 1] = (uint32_t)(out.size() - head - 2);
    }
    res.n_done = (uint32_t)ops.size();
}

int main(int argc, char** argv) {
    auto ctx = std::make_unique<VerilatedContext>();
    ctx->commandArgs(1, argv);  // nothing for Verilator (it would take +verilator+ options)
    auto model = std::make_unique<Top>(ctx.get());
    top = model.get();
#if BFM_TRACE
    std::unique_ptr<Tracer> tr;
    if (argc > 1) {
        ctx->traceEverOn(true);
        tr = std::make_unique<Tracer>();
        top->trace(tr.get(), 99);
        tr->open(argv[1]);
        tracer = tr.get();
    }
#else
    if (argc > 1) die("this build cannot write waveforms (build it traced)");
#endif
#if BFM_AXI
    axi_init();
#endif
#if BFM_AVALON
    avalon_init();
#endif
    // reset as the cocotb testbench does: 3 clocks in reset, one out
    top->rst = 1;
    idle_clocks(3);
    top->rst = 0;
    idle_clocks(1);
    const uint32_t ready[3] = {MAGIC_READY, VERSION, (uint32_t)(BFM_AXI * 1 + BFM_AVALON * 2 + BFM_PIO * 4)};
    write_all(ready, sizeof ready);

    std::vector<Op> ops;
    std::vector<uint8_t> codes;
    std::vector<uint32_t> values, data, out;
    for (;;) {
        uint32_t hdr[8];
        if (!read_exact(hdr, sizeof hdr)) break;  // the caller closed the pipe: done
        if (hdr[0] != MAGIC_REQ) die("not a request frame");
        if (hdr[1] == 2) break;  // quit
        const uint32_t flags = hdr[2], bus = hdr[3];
        timeout_clocks = hdr[4] ? hdr[4] : 1;
        codes.resize((hdr[5] + 3) & ~3u);
        values.resize(hdr[6]);
        data.resize(hdr[7]);
        if (!read_exact(codes.data(), codes.size()) || !read_exact(values.data(), values.size() * sizeof(uint32_t)) ||
            !read_exact(data.data(), data.size() * sizeof(uint32_t)))
            die("short request frame");
        out.clear();
        Result res;
        // unpack the ops: each code takes its operands in turn
        ops.resize(hdr[5]);
        size_t v = 0;
        bool ok = true;
        for (uint32_t i = 0; i < hdr[5] && ok; ++i) {
            const uint8_t c = codes[i];
            const unsigned n = c == OP_WRITE || c == OP_BURST_WRITE || c == OP_BURST_READ ? 3 : (c == OP_READ || c == OP_WAIT ? 1 : 0);
            if (!n || v + n > values.size()) {
                ok = false;
                res.status = ST_BAD;
                res.fail_index = i;
                break;
            }
            Op& op = ops[i];
            op.code = c;
            op.a = values[v];
            op.b = n > 1 ? values[v + 1] : 0;
            op.c = n > 2 ? values[v + 2] : 0;
            v += n;
        }
        const bool have = (bus == BUS_AXI && BFM_AXI) || (bus == BUS_AVALON && BFM_AVALON) ||
                          (bus == BUS_PIO && BFM_PIO);
        const uint64_t c0 = cycles;
        const double cpu0 = cpu_now();
        const auto t0 = std::chrono::steady_clock::now();
        if (!ok) {
        } else if (!have) {
            res.status = ST_BAD;
        } else if (flags & 1) {
            run_driver(bus, ops, out, res);
        } else {
            run_script(bus, ops, data, out, res);
        }
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const double cpu = cpu_now() - cpu0;
        uint32_t ans[8] = {MAGIC_ANS, res.status, res.n_done, res.fail_index, res.fail_resp, res.fail_len,
                           res.signal, (uint32_t)out.size()};
        const uint64_t dc = cycles - c0;
        char tail[24];
        std::memcpy(tail, &dc, 8);
        std::memcpy(tail + 8, &cpu, 8);
        std::memcpy(tail + 16, &wall, 8);
        write_all(ans, sizeof ans);
        write_all(tail, sizeof tail);
        write_all(out.data(), out.size() * sizeof(uint32_t));
#if BFM_TRACE
        if (tracer) tracer->flush();
#endif
    }
#if BFM_TRACE
    if (tracer) tracer->close();
#endif
    top->final();
    return 0;
}
