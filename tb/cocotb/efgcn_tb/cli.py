"""`python -m efgcn_tb.cli MODULE [--sim S] [--waves] [--config C]`: the entry behind `make sim`.

Convention: `tb/cocotb/test_<MODULE>.py` defines `sim_args(config: str | None) -> dict`,
returning `run()` keyword arguments: `sources` (required; generated package files first,
e.g. from `efgcn_tb.runner.config_sources(config)`), optionally `parameters`, `includes`,
`extra_env`, `toplevel`, `config`. Exits 1 when anything failed. Run from tb/cocotb
(sim/Makefile does): `python -m` puts it first on sys.path, where the test modules are
found here and, through cocotb, in the simulator (efgcn_tb.runner.check_importable).
"""
from __future__ import annotations

import argparse
import importlib
import inspect
import os
import sys

from efgcn_tb.runner import SIMS, TB_DIR, SimFailure, run

ALLOWED = {"sources", "parameters", "includes", "extra_env", "toplevel", "config"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="efgcn_tb.cli", description=__doc__.splitlines()[0])
    ap.add_argument("module", help="RTL module name; tests come from tb/cocotb/test_<module>.py")
    ap.add_argument("--sim", default="verilator", choices=SIMS)
    ap.add_argument("--waves", action="store_true", help="record a waveform in the build dir")
    ap.add_argument("--config", default=None, help="configuration/preset name for sim_args()")
    ap.add_argument("--testcase", default=None, help="run only the cocotb tests named so")
    ap.add_argument("--seed", type=int, default=None, help="COCOTB_RANDOM_SEED")
    a = ap.parse_args(argv)

    # Legacy cocotb variables would be read as test settings in the simulator: drop them.
    for name in ("MODULE", "TOPLEVEL", "TESTCASE"):
        os.environ.pop(name, None)

    test_module = f"test_{a.module}"
    try:
        args = module_args(a.module, a.config, sim=a.sim)
    except ConventionError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    args.setdefault("config", a.config)
    try:
        run(a.module, test_module=test_module, sim=a.sim, waves=a.waves, testcase=a.testcase,
            seed=a.seed, **args)
    except SimFailure as e:
        print(f"FAIL: {e}", file=sys.stderr)
        return 1
    return 0


class ConventionError(ValueError):
    """A test module that is missing or breaks the sim_args() convention."""


def module_args(module: str, config: str | None = None, sim: str = "verilator", **kw) -> dict:
    """`run()` arguments from tb/cocotb/test_<module>.py's sim_args(config, **kw), the build
    convention `make sim` and the module benches share. The test module is found by name, as
    cocotb finds it in the simulator: run from tb/cocotb."""
    test_module = f"test_{module}"
    try:
        tm = importlib.import_module(test_module)
    except ModuleNotFoundError as e:
        if e.name != test_module:
            raise
        if (TB_DIR / f"{test_module}.py").is_file():   # python -m from tb/cocotb finds it
            raise ConventionError(f"{test_module} is not importable: run `make -C sim sim "
                                  f"MODULE={module}` (it runs this from {TB_DIR})") from None
        raise ConventionError(f"no tb/cocotb/{test_module}.py for MODULE={module}") from None
    if not hasattr(tm, "sim_args"):
        raise ConventionError(f"{test_module}.py defines no sim_args(config)")
    # a sim_args(config, sim=...) may pick a smaller default for the slower simulator
    if "sim" in inspect.signature(tm.sim_args).parameters:
        kw["sim"] = sim
    args = dict(tm.sim_args(config, **kw))
    unknown = set(args) - ALLOWED
    if unknown or "sources" not in args:
        raise ConventionError(f"{test_module}.sim_args() returned keys {sorted(args)}; "
                              f"need 'sources', may have {sorted(ALLOWED)}")
    return args


if __name__ == "__main__":
    sys.exit(main())
