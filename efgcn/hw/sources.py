"""Generated hardware sources for one configuration: efgcn_cfg_pkg.sv, efgcn_params_pkg.sv and
the conv2..5 weight files (efgcn.hwgen), from a model bundle or, without one, from RANDOM
parameters, which every caller must say loudly (RANDOM_BANNER).
"""
from __future__ import annotations

from pathlib import Path

RANDOM_BANNER = """\
##########################################################################################
## NO MODEL BUNDLE GIVEN (BUNDLE=...): the weights, biases, polarity/position codes and
## requantisation constants of configuration {config!r} are RANDOM
## (efgcn.golden.quant.random_params, seed {seed}). Hardware built from them has the right
## shapes and meaningless numbers: fine for resources and timing, useless for
## classification. Pass BUNDLE=<exported model> for a real build.
##########################################################################################"""


def load_bundle(path: Path, cfg):
    """QuantParams of an exported model bundle (efgcn.model.export, docs/bundle-format.md)
    for `cfg`, which must fit the bundle's shapes and bits. Returns (params, description,
    warnings)."""
    path = Path(path)
    if not path.exists():
        raise SystemExit(f"error: model bundle {path} does not exist")
    from efgcn.bundle import BundleError, hw_config
    from efgcn.bundle import load_bundle as _load
    try:
        bundle = _load(path)
        cfg, warnings = hw_config(bundle, cfg)
    except BundleError as e:
        raise SystemExit(f"error: {e}") from None
    return bundle.params, f"bundle {path}", warnings


def generate_sources(config: str, outdir: Path, bundle: Path | None = None,
                     seed: int = 0) -> dict:
    """Write the generated packages and .mem files of `config` into `outdir`.

    Returns {"packages": [sv files in compile order], "mem": [.mem files], "random": bool,
    "parameters": description, "config": cfg}.
    """
    from efgcn.config import get_config
    from efgcn.hwgen import generate, rom_files
    cfg = get_config(config)
    warnings: list[str] = []
    if bundle:
        qp, desc, warnings = load_bundle(Path(bundle), cfg)
        random = False
    else:
        from efgcn.golden.quant import random_params
        qp, desc = random_params(cfg, seed), f"RANDOM (efgcn.golden.quant.random_params seed {seed})"
        random = True
    outdir = Path(outdir)
    pkgs = [Path(p).resolve() for p in generate(cfg, outdir, qp)]
    mem = sorted((outdir / f).resolve() for f in rom_files(cfg))
    return {"packages": pkgs, "mem": mem, "random": random, "parameters": desc, "config": cfg,
            "seed": seed if random else None, "warnings": warnings}


def banner(config: str, seed: int) -> str:
    return RANDOM_BANNER.format(config=config, seed=seed)
