#!/usr/bin/env python3
"""Everything the Vivado TCL reads that is generated per configuration, written into one build
directory (no Vivado needed):

    vivado/prepare.py --config b-128-100ms --out vivado/build/b-128-100ms [--bundle DIR]
                      [--mode bitstream | --mode ooc --module u_async_conv] [--top-stub]

* gen/: efgcn_cfg_pkg.sv, efgcn_params_pkg.sv, conv<l>_w.mem (efgcn.hwgen; from the model
  bundle, or RANDOM parameters, which is said loudly and recorded in config.tcl and in
  RANDOM_PARAMETERS.txt);
* sources.f: the ordered file list (generated packages, rtl/sv packages, the modules in
  dependency order, and for the bitstream the Verilog-2001 wrapper last), absolute paths;
* config.tcl: the TCL variables of this build (EFGCN(...)): part, board, top, file list,
  .mem files, XDC, PL clock, stream widths, pinned Vivado version (vivado/VIVADO_VERSION).

A bitstream needs rtl/sv/efgcn_top.sv. Until it lands, --top-stub puts the port stub
vivado/stubs/efgcn_top_stub.sv in its place (for the stubbed flow test; a bitstream built so
would contain no accelerator, and the flow says so at every step).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
from efgcn.hw import rtl_files  # noqa: E402
from efgcn.hw import sources as efgcn_gen  # noqa: E402

PART = "xczu7ev-ffvc1156-2-e"
BOARD_PART = "xilinx.com:zcu104:part0:1.1"
BD_NAME = "efgcn_bd"
WRAPPER_TOP = "efgcn_ip_wrap"
AXIS_BYTES = 8          # 64-bit event and grid streams (docs/rtl-interfaces.md, efgcn_top)
DMA_MM_WIDTH = 128      # AXI DMA memory-map width = the HP0 port width on the ZCU104 (pitfall 22)
DMA_LENGTH_WIDTH = 26   # AXI DMA buffer-length register: transfers up to 64 MiB


def pinned_version() -> str:
    return (HERE / "VIVADO_VERSION").read_text().strip()


def tcl_quote(value) -> str:
    if isinstance(value, (list, tuple)):
        return "[list " + " ".join(tcl_quote(v) for v in value) + "]"
    s = str(value)
    if any(c in s for c in "{}\\"):
        raise ValueError(f"cannot quote {s!r} for TCL")
    return "{" + s + "}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--out", required=True, help="build directory")
    ap.add_argument("--bundle", default=None, help="model bundle folder (default: RANDOM)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mode", choices=("bitstream", "ooc"), default="bitstream")
    ap.add_argument("--module", default=None, help="ooc: the module to synthesise")
    ap.add_argument("--top-stub", action="store_true",
                    help="use vivado/stubs/efgcn_top_stub.sv when rtl/sv has no efgcn_top")
    ap.add_argument("--board-part", default=BOARD_PART)
    a = ap.parse_args(argv)

    out = Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    gen = efgcn_gen.generate_sources(a.config, out / "gen", a.bundle, a.seed)
    cfg = gen["config"]
    marker = out / "RANDOM_PARAMETERS.txt"
    if gen["random"]:
        text = efgcn_gen.banner(a.config, a.seed)
        print(text, file=sys.stderr)
        marker.write_text(text + "\n")
    else:
        marker.unlink(missing_ok=True)
    for w in gen["warnings"]:
        print(f"warning: {w}", file=sys.stderr)
    if cfg.clock_hz != 200_000_000:
        print(f"warning: {a.config} asks for {cfg.clock_hz / 1e6:g} MHz; pl_clk0 is set to that",
              file=sys.stderr)

    known = rtl_files.discover()
    stub = False
    if a.mode == "bitstream":
        if rtl_files.TOP not in known:
            if not a.top_stub:
                print(f"error: rtl/sv has no {rtl_files.TOP}.sv yet, so there is nothing to build "
                      f"(the stubbed flow test passes --top-stub)", file=sys.stderr)
                return 2
            known = rtl_files.discover(extra=[rtl_files.TOP_STUB])
            stub = True
            print(f"WARNING: {rtl_files.TOP} is the PORT STUB {rtl_files.relpath(rtl_files.TOP_STUB)}"
                  f": this build contains NO accelerator", file=sys.stderr)
        files = rtl_files.file_list(rtl_files.TOP, gen["packages"], known)
        for f in rtl_files.file_list("efgcn_axil_regs", [], known):
            if f not in files:
                files.append(f)
        files.append(rtl_files.WRAPPER)
        top = WRAPPER_TOP
        xdc = [HERE / "xdc" / "efgcn_impl.xdc"]
    else:
        if not a.module:
            print("error: --mode ooc needs --module", file=sys.stderr)
            return 2
        if a.module not in known:
            print(f"error: no module {a.module} under rtl/sv (have: {', '.join(sorted(known))})",
                  file=sys.stderr)
            return 2
        files = rtl_files.file_list(a.module, gen["packages"], known)
        top = a.module
        xdc = [HERE / "xdc" / "efgcn_ooc.xdc"]
    missing = [f for f in files + xdc + gen["mem"] if not Path(f).is_file()]
    if missing:
        print(f"error: missing inputs: {missing}", file=sys.stderr)
        return 2

    # $readmemh("conv<l>_w.mem") in the RTL: Vivado finds the files through read_mem, and
    # copies in its working directory (the build dir) resolve the relative names as well.
    mem = []
    for p in gen["mem"]:
        dst = out / p.name
        dst.write_bytes(p.read_bytes())
        mem.append(dst)
    name = f"efgcn_{a.config}" + ("_STUB" if stub else "")
    sources_f = out / ("sources.f" if a.mode == "bitstream" else f"sources_{a.module}.f")
    sources_f.write_text(f"# GENERATED by vivado/prepare.py: {a.mode} sources of "
                         f"{a.config} in compile order\n"
                         + "".join(f"{Path(f).resolve()}\n" for f in files))
    settings = {
        "config": a.config, "mode": a.mode, "vivado_version": pinned_version(),
        "part": PART, "board_part": a.board_part, "top": top, "bd_name": BD_NAME,
        "sources_f": sources_f, "mem_files": [str(p) for p in mem],
        "xdc": [str(p) for p in xdc], "clk_mhz": f"{cfg.clock_hz / 1e6:g}",
        "axis_bytes": AXIS_BYTES, "dma_mm_width": DMA_MM_WIDTH,
        "dma_length_width": DMA_LENGTH_WIDTH, "random_params": int(gen["random"]),
        "parameters": gen["parameters"].replace("{", "(").replace("}", ")"),
        "top_stub": int(stub), "out_name": name, "vivado_dir": HERE, "build_dir": out,
    }
    tcl = out / ("config.tcl" if a.mode == "bitstream" else f"config_{a.module}.tcl")
    tcl.write_text(f"# GENERATED by vivado/prepare.py ({a.mode}, {a.config}). Do not edit.\n"
                   + "".join(f"set EFGCN({k}) {tcl_quote(v)}\n" for k, v in settings.items()))
    (out / f"{tcl.stem}.json").write_text(json.dumps(
        {k: (str(v) if isinstance(v, Path) else v) for k, v in settings.items()}, indent=1) + "\n")
    print(f"prepared {rtl_files.relpath(out)}: {len(files)} sources, "
          f"{len(gen['mem'])} .mem files, {rtl_files.relpath(tcl)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
