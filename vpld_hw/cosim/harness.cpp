// Bulk co-simulation harness: streams input vectors through the Verilated
// probed VPLD core (vpld_hw.gen.top.ProbedCore) from a job file, as fast as
// the model evaluates. Written for vpld_hw.cosim.bulk, which writes the job,
// builds this file against one core (bulk_top.h is generated per build: it
// names the model and its port widths) and reads the answers back.
//
// Usage: harness JOB OUT [WAVE]
//
// Job file (little-endian):
//   char[8]  "VPLDBLK1"
//   u32      cbs_words, x_words, y_words, probe_words   (32-bit words per value)
//   u32      n_configs, n_probe
//   u64      n_vectors
//   u64      count[n_configs]            vectors of each configuration, in order
//   u32      cbs[n_configs][cbs_words]   packed live CBS (vpld_hw.cbs packing)
//   u32      x[n_vectors][x_words]       packed inputs (signal i = bits W*i..)
//   u64      probe_index[n_probe]        vectors whose probes to record, increasing
// Output file: u32 y[n_vectors][y_words], then u32 probe[n_probe][probe_words].
// stdout: one JSON line {"seconds": <the streaming loop, wall>, "cpu_seconds": <its CPU time>,
//         "cycles": <clocks>}.
//
// Pipelined cores (one register per layer plus [hardware] fe_stages inside each FE:
// VPLD_LAT + 1 clocks of latency)
// take one vector per clock. The CBS is a live input of every layer, so a
// configuration may only change once the last vector of the previous one has
// left the last layer: the harness holds the CBS for VPLD_LAT extra
// clocks (a pipeline flush) at each change. With a few dozen vectors per
// configuration that costs a few per cent, and it is what the hardware would
// have to do too; carrying the CBS down the pipeline would need a CBS register
// per layer that the real core does not have.

#include <chrono>
#include <ctime>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include "verilated.h"
#include "bulk_top.h"  // Top, VPLD_FOLD, VPLD_PIPELINED, VPLD_TRACE, VPLD_LAYERS, VPLD_LAT, *_BITS, PROBE_SEG_*
#if VPLD_TRACE == 1
#include "verilated_fst_c.h"
typedef VerilatedFstC Tracer;
#elif VPLD_TRACE == 2
#include "verilated_vcd_c.h"
typedef VerilatedVcdC Tracer;
#endif

static const unsigned CBS_WORDS = (CBS_BITS + 31) / 32;
static const unsigned X_WORDS = (X_BITS + 31) / 32;
static const unsigned Y_WORDS = (Y_BITS + 31) / 32;
static const unsigned PROBE_WORDS = (PROBE_BITS + 31) / 32;

#include "ports.h"  // put / get: a port as 32-bit words

static void die(const char* what) {
    std::fprintf(stderr, "harness: %s\n", what);
    std::exit(2);
}

template <typename T>
static void read_into(FILE* f, T* dst, size_t n, const char* what) {
    if (n && std::fread(dst, sizeof(T), n, f) != n) die(what);
}

// Copy bits [lo, hi) of src into the same positions of dst.
static void copy_bits(const uint32_t* src, uint32_t* dst, unsigned lo, unsigned hi) {
    for (unsigned b = lo; b < hi;) {
        unsigned w = b / 32, s = b % 32;
        unsigned n = 32 - s < hi - b ? 32 - s : hi - b;
        uint32_t mask = (n == 32 ? 0xffffffffu : ((1u << n) - 1u)) << s;
        dst[w] = (dst[w] & ~mask) | (src[w] & mask);
        b += n;
    }
}

int main(int argc, char** argv) {
    if (argc < 3) die("usage: harness JOB OUT [WAVE]");
    FILE* f = std::fopen(argv[1], "rb");
    if (!f) die("cannot open the job file");
    char magic[8];
    read_into(f, magic, 8, "short header");
    if (std::memcmp(magic, "VPLDBLK1", 8) != 0) die("not a bulk job file");
    uint32_t hdr[6];
    read_into(f, hdr, 6, "short header");
    if (hdr[0] != CBS_WORDS || hdr[1] != X_WORDS || hdr[2] != Y_WORDS || hdr[3] != PROBE_WORDS)
        die("the job's word counts do not match this core");
    const uint32_t n_configs = hdr[4], n_probe = hdr[5];
    uint64_t n_vectors;
    read_into(f, &n_vectors, 1, "short header");
    std::vector<uint64_t> count(n_configs);
    std::vector<uint32_t> cbs((size_t)n_configs * CBS_WORDS);
    std::vector<uint32_t> x((size_t)n_vectors * X_WORDS);
    std::vector<uint64_t> probe_index(n_probe);
    read_into(f, count.data(), count.size(), "short count table");
    read_into(f, cbs.data(), cbs.size(), "short CBS table");
    read_into(f, x.data(), x.size(), "short input table");
    read_into(f, probe_index.data(), probe_index.size(), "short probe table");
    std::fclose(f);
    uint64_t total = 0;
    for (uint64_t c : count) total += c;
    if (total != n_vectors) die("vector counts do not add up to n_vectors");

    std::vector<uint32_t> y((size_t)n_vectors * Y_WORDS, 0);
    std::vector<uint32_t> probes((size_t)n_probe * PROBE_WORDS, 0);
    // slot[v] = which probe record vector v fills (or -1); only when probing
    std::vector<int32_t> slot(n_probe ? n_vectors : 0, -1);
    for (uint32_t i = 0; i < n_probe; ++i) {
        if (probe_index[i] >= n_vectors) die("probe index out of range");
        slot[probe_index[i]] = (int32_t)i;
    }

    auto ctx = std::make_unique<VerilatedContext>();
    auto top = std::make_unique<Top>(ctx.get());
#if VPLD_TRACE
    std::unique_ptr<Tracer> tracer;
    if (argc > 3) {
        ctx->traceEverOn(true);
        tracer = std::make_unique<Tracer>();
        top->trace(tracer.get(), 99);
        tracer->open(argv[3]);
    }
    uint64_t time = 0;
#define DUMP() do { if (tracer) tracer->dump(time); time += 5; } while (0)
#else
#define DUMP() do { } while (0)
#endif
    uint32_t pbuf[PROBE_WORDS];
    uint64_t cycles = 0;

#if VPLD_PIPELINED
    top->rst = 0;
    top->clk = 0;
#endif
    top->eval();
    auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();  // CPU time too: the wall clock of a shared machine says little
    uint64_t base = 0;
    for (uint32_t c = 0; c < n_configs; ++c) {
        put(top->cbs, &cbs[(size_t)c * CBS_WORDS]);
        const uint64_t n = count[c];
#if VPLD_FOLD
        // a folded core (vpld_hw.gen.fold) holds one vector at a time: the vector and a
        // start pulse in one clock, then VPLD_LAT clocks of its sequence; y and the probe
        // (each FAB's mux outputs and FE output, held in registers) answer it.
        for (uint64_t t = 0; t < n; ++t) {
            put(top->x, &x[(base + t) * X_WORDS]);
            top->start = 1;
            for (unsigned k = 0; k <= VPLD_LAT; ++k) {
                top->clk = 0;
                top->eval();
                DUMP();
                top->clk = 1;
                top->eval();
                DUMP();
                top->start = 0;
            }
            top->clk = 0;
            top->eval();
            get(top->y, &y[(base + t) * Y_WORDS]);
            if (n_probe && slot[base + t] >= 0) get(top->probe, &probes[(size_t)slot[base + t] * PROBE_WORDS]);
        }
        cycles += n * (VPLD_LAT + 1);
#elif VPLD_PIPELINED
        // cycle t: vector base+t enters layer 1; layer l (0-based) works on
        // the vector that entered l clocks ago; y after the clock edge is the
        // vector that entered VPLD_LAT clocks ago (with fe_stages, layer l reads
        // the vector that entered l * (1 + fe_stages) clocks ago).
        const uint64_t lat = VPLD_LAT;  // latency - 1: layers x (1 + fe_stages) - 1
        for (uint64_t t = 0; t < n + lat; ++t) {
            if (t < n) put(top->x, &x[(base + t) * X_WORDS]);
            top->clk = 0;
            top->eval();
            DUMP();
            if (n_probe) {
                bool got = false;
                for (unsigned g = 0; g < PROBE_SEGS; ++g) {
                    const uint64_t d = PROBE_SEG_AT[g];
                    if (t < d || t - d >= n) continue;
                    int32_t s = slot[base + t - d];
                    if (s < 0) continue;
                    if (!got) { get(top->probe, pbuf); got = true; }
                    copy_bits(pbuf, &probes[(size_t)s * PROBE_WORDS], PROBE_SEG_LO[g], PROBE_SEG_HI[g]);
                }
            }
            top->clk = 1;
            top->eval();
            DUMP();
            if (t >= lat) get(top->y, &y[(base + t - lat) * Y_WORDS]);
        }
        cycles += n + lat;
#else
        for (uint64_t t = 0; t < n; ++t) {
            put(top->x, &x[(base + t) * X_WORDS]);
            top->eval();
            DUMP();
            get(top->y, &y[(base + t) * Y_WORDS]);
            if (n_probe && slot[base + t] >= 0) get(top->probe, &probes[(size_t)slot[base + t] * PROBE_WORDS]);
        }
        cycles += n;
#endif
        base += n;
    }
    double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    double cpu_seconds = double(std::clock() - c0) / CLOCKS_PER_SEC;
#if VPLD_TRACE
    if (tracer) tracer->close();
#endif
    top->final();

    FILE* o = std::fopen(argv[2], "wb");
    if (!o) die("cannot write the output file");
    if (std::fwrite(y.data(), sizeof(uint32_t), y.size(), o) != y.size() ||
        std::fwrite(probes.data(), sizeof(uint32_t), probes.size(), o) != probes.size())
        die("short write of the output file");
    std::fclose(o);
    std::printf("{\"seconds\": %.9f, \"cpu_seconds\": %.9f, \"cycles\": %llu}\n", seconds, cpu_seconds,
                (unsigned long long)cycles);
    return 0;
}
