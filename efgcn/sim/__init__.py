"""Native (Verilator C++, no Python per cycle) simulation of the whole core, efgcn_top.

* `efgcn.sim.build`: the Verilator toolchain (`setup_verilator`), the generated hardware files
  of a (configuration, parameters) pair (`hw_sources`) and the cached harness build (`build`);
* `efgcn.sim.native`: `run(cfg, params, beats, pace=..., stall=...)` -> `NativeRun`, the
  golden comparison (`golden_verdict`, `check_against_golden`) and per-grid timing;
* harness/efgcn_sim_main.cpp: the C++ testbench (AXI-Stream in/out, AXI-Lite registers;
  the register words come from efgcn.regmap through a generated header).
"""
