"""The event-half test configurations: named variants (configuration, parameter recipe, HDL
parameters) of u_async_conv, and the parameter recipes (random, wide, saturating). Shared by
tb/cocotb/test_u_async_conv.py, test_u_maxpool.py and scripts/bench_event_half.py."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from efgcn.config import Config, get_config
from efgcn.golden.quant import LayerParams, QuantParams, random_params
from efgcn.hwgen import generate
from efgcn_tb.runner import SIM_BUILD

# name: (configuration, parameter recipe, HDL parameters)
VARIANTS = {
    "tiny-32": ("tiny-32", "seed:1", {}),                       # 2 units x 15 steps, 8 bit
    "tiny-32-wide": ("tiny-32", "wide:1", {}),                  # same, top clamp often hit
    "tiny-32-u3": ("tiny-32", "seed:2", {"N_UNITS": 3}),        # 3 x 10
    "tiny-32-u30": ("tiny-32", "seed:3", {"N_UNITS": 30}),      # 30 x 1: one event per cycle
    "tiny-32-u1": ("tiny-32", "seed:4", {"N_UNITS": 1}),        # 1 x 30: slower than II
    "tiny-32-sat": ("tiny-32", "sat:5", {}),                    # saturation, 8 bit
    "tiny-64-6bit-sat": ("tiny-64-6bit", "sat:6", {}),          # saturation, 6 bit, dim 16
    "tiny-64-6bit": ("tiny-64-6bit", "seed:7", {}),
    "s-128-100ms-6bit": ("s-128-100ms-6bit", "seed:8", {}),     # a paper configuration
    "b-128-100ms": ("b-128-100ms", "seed:9", {}),
    "tiny-32-ii8": ("tiny-32-ii8", "seed:10", {}),              # II = 8: 4 units x 8 steps
    "tiny-32-ii4": ("tiny-32-ii4", "seed:11", {}),              # II = 4: 8 units x 4 steps
}
DEFAULT = "tiny-32-wide"
def sat_params(cfg: Config, seed: int) -> QuantParams:
    """conv1 parameters that reach both clamps often, with the extreme codes the format
    allows: |w| = 255 rows, position codes up to 255, a dt table different from (and with a
    negative entry unlike) the position table, polarity codes +-255, int32-extreme biases."""
    base = random_params(cfg, seed)
    rng = np.random.default_rng(seed + 1000)
    dim, bits = cfg.dim(1), cfg.bits[0]
    top = (1 << bits) - 1
    w = rng.integers(-255, 256, size=(dim, 4))
    w[0] = 255
    w[1] = -255
    w[2] = (255, -255, 255, -255)
    bias = rng.integers(-300_000, 300_001, size=dim)
    bias[3] = (1 << 31) - 1
    bias[4 % dim] = -(1 << 31)
    shift = 38
    mult = int(2 * top / 100_000 * (1 << shift))        # |acc| ~ 1e5 -> about +-2 code ranges
    zp = 0 if bits == 6 else 17
    lp = LayerParams(w, bias, mult, shift, zp, bits, (0, 85, 170, 255), (0, 200, -100, 255))
    qp = QuantParams([lp] + base.layers[1:], (-255, 255), base.head)
    qp.check(cfg)
    return qp


def make_params(cfg: Config, recipe: str) -> QuantParams:
    kind, _, n = recipe.partition(":")
    if kind == "seed":
        return random_params(cfg, int(n))
    if kind == "sat":
        return sat_params(cfg, int(n))
    if kind == "wide":
        qp = random_params(cfg, int(n))
        lp = qp.layers[0]
        qp = QuantParams([dataclasses.replace(lp, mult=2 * lp.mult)] + qp.layers[1:],
                         qp.pol_code, qp.head)
        qp.check(cfg)
        return qp
    raise ValueError(f"unknown parameter recipe {recipe!r}")


def variant(name: str | None) -> tuple[Config, str, dict]:
    name = name or DEFAULT
    if name in VARIANTS:
        c, recipe, hdl = VARIANTS[name]
        return get_config(c), recipe, dict(hdl)
    return get_config(name), "seed:1", {}


def generated_sources(name: str, cfg: Config, recipe: str) -> list[Path]:
    out = SIM_BUILD / "gen" / f"{name}.{recipe.replace(':', '')}"
    return [Path(p) for p in generate(cfg, out, params=make_params(cfg, recipe))]
