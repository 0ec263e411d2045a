"""How efgcn_top is built and run under cocotb: its sources (generated packages + the
instantiation closure, efgcn.hw.rtl_files), the build folder with the weight files, the fast
Verilator flags, and `run_top`. Shared by tb/cocotb/test_efgcn_top.py and the benches."""
from __future__ import annotations

import shutil
import time
from pathlib import Path

from efgcn.hw import rtl_files
from efgcn_tb.channels import gen_dir, gen_sources, make_config
from efgcn_tb.runner import SIM_BUILD, TB_DIR, run


def top_sources(config: str, seed: int = 1) -> list[Path]:
    """Generated packages (random_params(cfg, seed)) + efgcn_top's instantiation closure."""
    gen = gen_sources(config, seed)                # efgcn_cfg_pkg, efgcn_params_pkg
    return rtl_files.file_list("efgcn_top", gen)


def build_dir(config: str, sim: str, seed: int = 1, tag: str | None = "",
              path: str | None = None) -> Path:
    """Build (and run) directory of one configuration; the weight files are copied there:
    efgcn_top reads them by the names its package gives (WFILE<l>, efgcn.hwgen.weight_file)
    from the simulator's working directory."""
    from efgcn.hwgen import rom_files
    name = path or (f"{config}.seed{seed}" + (f"-{tag}" if tag else ""))
    d = SIM_BUILD / "efgcn_top" / sim / name
    d.mkdir(parents=True, exist_ok=True)
    for f in rom_files(make_config(config)):
        src = gen_dir(config, seed) / f
        dst = d / src.name
        if not dst.exists() or dst.read_bytes() != src.read_bytes():
            shutil.copyfile(src, dst)
    return d


# Verilator builds see only the top's ports (efgcn_tb.runner.BUILD_ARGS: ~4x faster than
# cocotb_tools' default). probes adds read access to the few internal signals the benchmark
# watches (a .vlt file: u_sync_conv busy_o).
PROBE_VLT = TB_DIR / "hdl" / "efgcn_top_probes.vlt"


def top_args(config: str, sim: str = "verilator", seed: int = 1, env: dict | None = None,
             probes: bool = False) -> dict:
    srcs = top_sources(config, seed)
    if probes and sim == "verilator":
        srcs = [PROBE_VLT, *srcs]
    bdir = build_dir(config, sim, seed, "probes" if probes else "")
    return {"sources": srcs, "toplevel": "efgcn_top", "config": config, "build_dir": bdir,
            "extra_env": {"EFGCN_PARAMS_SEED": str(seed), **(env or {})}}


def run_top(config: str, sim: str, tests: list[str], seed: int = 1, env: dict | None = None,
            probes: bool = False, test_module: str = "test_efgcn_top"):
    """Run the cocotb tests `tests` of `test_module` on efgcn_top (one build per
    configuration, simulator, seed and probes)."""
    t0 = time.time()
    res = run("efgcn_top", test_module=test_module, sim=sim, testcase=",".join(tests),
              **top_args(config, sim, seed, env, probes))
    print(f"efgcn_top {config} on {sim}: {','.join(tests)} in {time.time() - t0:.1f} s")
    return res
