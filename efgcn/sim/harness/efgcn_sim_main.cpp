// SPDX-License-Identifier: MIT
//
// Native Verilator testbench of the whole EFGCN core, through its Vivado wrapper
// (rtl/wrap/efgcn_ip_wrap.v: AXI-Stream in/out, AXI4-Lite registers, aresetn). No Python
// runs per cycle. Built and driven by efgcn.sim.native (docs: efgcn/sim/__init__.py).
//
//   efgcn_sim --in BEATS.u64 --out DIR [--pace max|realtime|rate:<events/s>]
//             [--clock-hz 200000000] [--sensor W H] [--stall N:M] [--burst B]
//             [--max-cycles C] [--poll P]
//
// Input: 64-bit little-endian beats (efgcn/golden/packing.py). Pacing: max = a beat whenever
// tready allows; realtime = a beat not before its stream time (contracts §3 extended time;
// a segment starts at the stream start and after every RESET beat; malformed, out-of-sensor
// and backwards beats are refused by the core and go without waiting); rate:R = beat i not
// before cycle
// floor(i * clock_hz / R). Realtime: the first timed beat of a segment goes as soon as
// tready allows and its handshake cycle is the origin; a later beat with extended time
// `now` waits until origin + (now - ts_first) * clock_hz/1e6. m_axis_tready is low for N of
// every M cycles with --stall N:M.
//
// Cycle numbering: cycle 0 is the first rising edge after aresetn goes high; a handshake
// "at cycle c" happens at rising edge c (valid and ready both high just before it).
//
// The run ends once every beat is accepted, no output burst is open and STATUS.idle reads 1
// (polled over AXI-Lite every P cycles throughout; idle with output pending fails, exit 5).
// Then every register of the map is read over AXI-Lite. Files written to DIR:
//   out_beats.u64      every m_axis beat, in order
//   accept_cycles.u64  per input beat, the cycle of its handshake (2^64-1: never accepted)
//   grid_cycles.u64    per output burst, (cycle of its first beat, cycle of its last beat)
//   counters.json      {"cycles", "beats_in", "beats_accepted", "beats_out", "grids", ...,
//                       "registers": {WORD: value}}  (every readable word of efgcn.regmap,
//                       from the generated efgcn_regmap.h; the counters after a CTRL
//                       snapshot write, as software reads them)
// Exit status: 0 done; 2 bad arguments or input file; 3 cycle limit reached (stderr names
// what was pending); 4 a protocol error on m_axis (tlast not at the burst length); 5 STATUS.idle
// read 1 while output was pending (polled every P cycles throughout the run).
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "Vefgcn_ip_wrap.h"
#include "verilated.h"
#include "efgcn_regmap.h"   // written by efgcn.sim.build from efgcn.sim.regmap

namespace {

constexpr uint64_t NEVER = ~uint64_t(0);

struct Args {
  std::string in, out, pace = "max";
  double clock_hz = 200e6, rate = 0;
  uint32_t sensor_w = 0, sensor_h = 0;
  uint64_t stall_n = 0, stall_m = 1, burst = 0, max_cycles = 0, poll = 1024;
};

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr, "efgcn_sim: %s\n", why);
  std::exit(2);
}

uint64_t to_u64(const char* s, const char* what) {
  char* end = nullptr;
  unsigned long long v = std::strtoull(s, &end, 10);
  if (!*s || *end) {
    std::string m = std::string(what) + ": not a non-negative integer: " + s;
    usage(m.c_str());
  }
  return v;
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    std::string k = argv[i];
    auto val = [&](void) -> const char* {
      if (i + 1 >= argc) usage((k + " needs a value").c_str());
      return argv[++i];
    };
    if (k == "--in") a.in = val();
    else if (k == "--out") a.out = val();
    else if (k == "--pace") a.pace = val();
    else if (k == "--clock-hz") a.clock_hz = double(to_u64(val(), "--clock-hz"));
    else if (k == "--sensor") { a.sensor_w = to_u64(val(), "--sensor W"); a.sensor_h = to_u64(val(), "--sensor H"); }
    else if (k == "--burst") a.burst = to_u64(val(), "--burst");
    else if (k == "--max-cycles") a.max_cycles = to_u64(val(), "--max-cycles");
    else if (k == "--poll") a.poll = to_u64(val(), "--poll");
    else if (k == "--stall") {
      std::string s = val();
      size_t c = s.find(':');
      if (c == std::string::npos) usage("--stall wants N:M (tready low N of every M cycles)");
      a.stall_n = to_u64(s.substr(0, c).c_str(), "--stall N");
      a.stall_m = to_u64(s.substr(c + 1).c_str(), "--stall M");
      if (a.stall_m == 0 || a.stall_n >= a.stall_m) usage("--stall N:M needs 0 <= N < M");
    } else if (k.rfind("+verilator", 0) == 0) {
      // Verilator's own runtime options pass through
    } else usage(("unknown option " + k).c_str());
  }
  if (a.in.empty() || a.out.empty()) usage("--in and --out are required");
  if (a.pace.rfind("rate:", 0) == 0) {
    a.rate = std::strtod(a.pace.c_str() + 5, nullptr);
    if (!(a.rate > 0)) usage("--pace rate:R needs R > 0 (events per second)");
    a.pace = "rate";
  } else if (a.pace != "max" && a.pace != "realtime") {
    usage("--pace must be max, realtime or rate:<events/s>");
  }
  if (a.pace == "realtime" && (a.sensor_w == 0 || a.sensor_h == 0))
    usage("--pace realtime needs --sensor W H (out-of-sensor events do not advance time)");
  if (a.poll == 0) a.poll = 1;
  return a;
}

std::vector<uint64_t> read_beats(const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) usage(("cannot open input " + path).c_str());
  std::fseek(f, 0, SEEK_END);
  long n = std::ftell(f);
  std::fseek(f, 0, SEEK_SET);
  if (n < 0 || n % 8) { std::fclose(f); usage((path + ": size is not a multiple of 8 bytes").c_str()); }
  std::vector<uint64_t> v(size_t(n) / 8);
  // the host is little-endian (x86-64, aarch64): the file's byte order
  if (!v.empty() && std::fread(v.data(), 8, v.size(), f) != v.size()) {
    std::fclose(f); usage(("short read of " + path).c_str());
  }
  std::fclose(f);
  return v;
}

void write_u64(const std::string& path, const std::vector<uint64_t>& v) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f || (!v.empty() && std::fwrite(v.data(), 8, v.size(), f) != v.size())) {
    std::fprintf(stderr, "efgcn_sim: cannot write %s\n", path.c_str());
    std::exit(2);
  }
  std::fclose(f);
}

// Earliest cycle for each beat under realtime pacing: the host's view of contracts §3.
class RealtimePacer {
 public:
  RealtimePacer(double cycles_per_us, uint32_t w, uint32_t h) : cpu_(cycles_per_us), w_(w), h_(h) {}
  // The earliest cycle of `beat`, `ready_at` being the first cycle it could be sent at all.
  uint64_t earliest(uint64_t beat, uint64_t ready_at) {
    unsigned kind = unsigned(beat >> 62);
    bool reserved = ((beat >> 57) & 0x1f) != 0;
    if (kind == 3 || reserved) return ready_at;            // malformed: refused, no time
    if (kind == 2) { started_ = false; return ready_at; }  // RESET: next timed beat restarts
    if (kind == 0) {
      uint32_t x = uint32_t((beat >> 32) & 0xfff), y = uint32_t((beat >> 44) & 0xfff);
      if (x >= w_ || y >= h_) return ready_at;             // out of sensor: refused
    }
    uint32_t ts = uint32_t(beat);
    if (!started_) {                                       // origin: this beat's handshake
      started_ = true;
      origin_pending_ = true;
      now_ = origin_t_ = ts;
      return ready_at;
    }
    uint32_t d = ts - uint32_t(now_);                       // mod 2^32
    if (d >= 0x80000000u) return ready_at;                  // backwards: refused at once
    now_ += d;
    uint64_t at = origin_c_ + uint64_t(double(now_ - origin_t_) * cpu_);
    return at > ready_at ? at : ready_at;
  }
  // Called with the handshake cycle of every beat: the segment's first timed beat sets the
  // origin its later beats are paced from.
  void accepted(uint64_t cycle) {
    if (origin_pending_) { origin_c_ = cycle; origin_pending_ = false; }
  }
 private:
  double cpu_;
  uint32_t w_, h_;
  bool started_ = false, origin_pending_ = false;
  uint64_t now_ = 0, origin_t_ = 0, origin_c_ = 0;
};

class Bench {
 public:
  Bench(const Args& a, std::vector<uint64_t> beats)
      : a_(a), beats_(std::move(beats)), accept_(beats_.size(), NEVER),
        pacer_(a.clock_hz / 1e6, a.sensor_w, a.sensor_h) {
    ctx_ = std::make_unique<VerilatedContext>();
    top_ = std::make_unique<Vefgcn_ip_wrap>(ctx_.get(), "TOP");
  }

  int run() {
    reset();
    next_at_ = earliest(0, 0);
    while (true) {
      // STATUS every P cycles: the run ends on idle once the input is consumed and no burst is
      // half out; idle while output is pending (a burst half out or m_axis_tvalid high) is a
      // core error, since an output beat keeps the core busy for IDLE_QUIET cycles (far more
      // than the few cycles of the read)
      if (cycle_ - last_poll_ >= a_.poll) {
        last_poll_ = cycle_;
        bool out_pending = !open_.empty() || top_->m_axis_tvalid;
        status_ = read_reg(EFGCN_REG_STATUS);
        if ((status_ & 1) && out_pending) {
          std::fprintf(stderr, "efgcn_sim: STATUS.idle read 1 at cycle %" PRIu64 " with output "
                       "pending (%zu beats of burst %zu out, m_axis_tvalid %u)\n", cycle_,
                       open_.size(), grid_cycles_.size() / 2, unsigned(top_->m_axis_tvalid));
          write_files();
          return 5;
        }
        if ((status_ & 1) && next_ == beats_.size() && open_.empty()) break;
      }
      tick();
      if (a_.max_cycles && cycle_ >= a_.max_cycles) return limit_reached();
      if (proto_error_) return 4;
    }
    // the counters read a shadow: fill it from the live counters in one edge, then read all
    write_reg(EFGCN_REG_CTRL, EFGCN_CTRL_SNAPSHOT);
    for (const auto& r : EFGCN_REGS) regs_.push_back(read_reg(r.addr));
    write_files();
    return 0;
  }

 private:
  uint64_t earliest(size_t i, uint64_t ready_at) {
    if (i >= beats_.size()) return NEVER;
    if (a_.pace == "realtime") return pacer_.earliest(beats_[i], ready_at);
    if (a_.pace == "rate") {
      uint64_t at = uint64_t(double(i) * a_.clock_hz / a_.rate);
      return at > ready_at ? at : ready_at;
    }
    return ready_at;
  }

  void reset() {
    top_->aresetn = 0;
    top_->s_axis_tvalid = 0;
    top_->s_axis_tdata = 0;
    top_->m_axis_tready = 0;
    top_->s_axil_awvalid = top_->s_axil_wvalid = top_->s_axil_arvalid = 0;
    top_->s_axil_bready = top_->s_axil_rready = 0;
    top_->s_axil_wstrb = 0;
    for (int i = 0; i < 8; ++i) { top_->aclk = 0; top_->eval(); top_->aclk = 1; top_->eval(); }
    top_->aresetn = 1;
  }

  // One clock cycle: drive inputs for rising edge `cycle_`, settle, take the handshakes.
  void tick() {
    bool v = next_ < beats_.size() && cycle_ >= next_at_;
    top_->s_axis_tvalid = v;
    top_->s_axis_tdata = v ? beats_[next_] : 0;
    bool rdy = !(a_.stall_n && (cycle_ % a_.stall_m) < a_.stall_n);
    top_->m_axis_tready = rdy;
    top_->aclk = 0;
    top_->eval();
    if (v) {
      if (top_->s_axis_tready) {
        accept_[next_] = cycle_;
        if (a_.pace == "realtime") pacer_.accepted(cycle_);
        ++next_;
        next_at_ = earliest(next_, cycle_ + 1);
      } else {
        ++stalled_;
      }
    }
    if (rdy && top_->m_axis_tvalid) {
      if (open_.empty()) first_out_ = cycle_;
      open_.push_back(top_->m_axis_tdata);
      bool last = top_->m_axis_tlast;
      if (a_.burst && ((open_.size() == a_.burst) != last)) {
        std::fprintf(stderr, "efgcn_sim: burst %zu: tlast %s after %zu beats (burst length %" PRIu64 ") at cycle %" PRIu64 "\n",
                     grid_cycles_.size() / 2, last ? "came" : "missing", open_.size(), a_.burst, cycle_);
        proto_error_ = true;
      }
      if (last) {
        out_.insert(out_.end(), open_.begin(), open_.end());
        open_.clear();
        grid_cycles_.push_back(first_out_);
        grid_cycles_.push_back(cycle_);
      }
    }
    top_->aclk = 1;
    top_->eval();
    ++cycle_;
  }

  // AXI4-Lite read of word address `addr` (byte address 4*addr); streams keep running.
  uint32_t read_reg(uint32_t addr) {
    top_->s_axil_araddr = addr * 4;
    top_->s_axil_arvalid = 1;
    top_->s_axil_rready = 0;
    for (int guard = 0; guard < 64; ++guard) {
      // arready depends on registers only (efgcn_axil_regs): valid to sample before the edge
      top_->aclk = 0; top_->eval();
      bool took = top_->s_axil_arready;
      tick();
      if (took) break;
    }
    top_->s_axil_arvalid = 0;
    top_->s_axil_rready = 1;
    uint32_t data = 0;
    for (int guard = 0; guard < 64; ++guard) {
      top_->aclk = 0; top_->eval();
      bool got = top_->s_axil_rvalid;
      data = top_->s_axil_rdata;
      tick();
      if (got) break;
    }
    top_->s_axil_rready = 0;
    return data;
  }

  // AXI4-Lite write (AW and W together, then B); streams keep running.
  void write_reg(uint32_t addr, uint32_t data) {
    top_->s_axil_awaddr = addr * 4;
    top_->s_axil_awvalid = 1;
    top_->s_axil_wdata = data;
    top_->s_axil_wstrb = 0xf;
    top_->s_axil_wvalid = 1;
    top_->s_axil_bready = 0;
    for (int guard = 0; guard < 64 && (top_->s_axil_awvalid || top_->s_axil_wvalid); ++guard) {
      top_->aclk = 0; top_->eval();
      bool aw = top_->s_axil_awready, w = top_->s_axil_wready;
      tick();
      if (aw) top_->s_axil_awvalid = 0;
      if (w) top_->s_axil_wvalid = 0;
    }
    top_->s_axil_bready = 1;
    for (int guard = 0; guard < 64; ++guard) {
      top_->aclk = 0; top_->eval();
      bool got = top_->s_axil_bvalid;
      tick();
      if (got) break;
    }
    top_->s_axil_bready = 0;
    top_->s_axil_wstrb = 0;
  }

  int limit_reached() {
    uint32_t st = read_reg(EFGCN_REG_STATUS);
    std::fprintf(stderr,
        "efgcn_sim: cycle limit %" PRIu64 " reached with work pending: input beats accepted %zu of %zu%s; "
        "grids out %zu%s; STATUS 0x%x (idle %u, input back-pressured %u, internal error %u); "
        "m_axis_tvalid %u\n",
        a_.max_cycles, next_, beats_.size(),
        next_ < beats_.size() ? (cycle_ < next_at_ ? " (next beat waits for its pacing time)" : " (next beat refused by tready)") : "",
        grid_cycles_.size() / 2,
        open_.empty() ? "" : (" + a burst open with " + std::to_string(open_.size()) + " beats").c_str(),
        st, st & 1, (st >> 1) & 1, (st >> 2) & 1, unsigned(top_->m_axis_tvalid));
    write_files();
    return 3;
  }

  void write_files() {
    write_u64(a_.out + "/out_beats.u64", out_);
    write_u64(a_.out + "/accept_cycles.u64", accept_);
    write_u64(a_.out + "/grid_cycles.u64", grid_cycles_);
    std::string p = a_.out + "/counters.json";
    FILE* f = std::fopen(p.c_str(), "w");
    if (!f) { std::fprintf(stderr, "efgcn_sim: cannot write %s\n", p.c_str()); std::exit(2); }
    std::fprintf(f, "{\"cycles\": %" PRIu64 ", \"beats_in\": %zu, \"beats_accepted\": %zu, "
                 "\"beats_out\": %zu, \"grids\": %zu, \"open_burst_beats\": %zu, "
                 "\"input_stall_cycles\": %" PRIu64 ", \"pace\": \"%s\", \"registers\": {",
                 cycle_, beats_.size(), next_, out_.size(), grid_cycles_.size() / 2, open_.size(),
                 stalled_, a_.pace.c_str());
    for (size_t i = 0; i < regs_.size(); ++i)
      std::fprintf(f, "%s\"%s\": %u", i ? ", " : "", EFGCN_REGS[i].name, regs_[i]);
    std::fprintf(f, "}}\n");
    std::fclose(f);
  }

  Args a_;
  std::vector<uint64_t> beats_, accept_, out_, open_, grid_cycles_;
  std::vector<uint32_t> regs_;
  RealtimePacer pacer_;
  std::unique_ptr<VerilatedContext> ctx_;
  std::unique_ptr<Vefgcn_ip_wrap> top_;
  uint64_t cycle_ = 0, next_at_ = 0, first_out_ = 0, last_poll_ = 0, stalled_ = 0;
  size_t next_ = 0;
  uint32_t status_ = 0;
  bool proto_error_ = false;
};

}  // namespace

int main(int argc, char** argv) {
  Args a = parse(argc, argv);
  Bench b(a, read_beats(a.in));
  int rc = b.run();
  return rc;
}
