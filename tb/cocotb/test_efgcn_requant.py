"""cocotb tests for rtl/sv/efgcn_requant.sv (requantisation, docs/contracts.md §5); the pytest
entries and sim_args() are at the bottom.

The unit is shared by conv1 (u_ac_unit) and the sync convolutions, so it is checked on its own
at the edges of its parameter ranges (ACC_W 2..96, SHIFT 1..62, BITS 1..16, MULT 0..2^31-1,
ZP 0..2^BITS-1), not only at the values one configuration happens to use:
  * requant_values: accumulators at both ends of the ACC_W range, 0, +-1, at and next to
    every rounding half-point and clamp threshold near the output range, and random ones at
    every magnitude; en_i random (a held pipeline keeps its values). Every output compared
    with the contract's formula; where that fits int64 also with efgcn.golden.quant.requantise
    (the golden model's own function, which is exact there);
  * test_efgcn_requant_rejects: a parameter one step outside its range stops the simulation
    with the module's $fatal message; the edges themselves are the SETS "smallest",
    "largest" and "mult0", which must build and pass (so the range checks are exact).
"""
from __future__ import annotations

import os
import random
from pathlib import Path

import cocotb
import pytest
from cocotb.clock import Clock
from cocotb.triggers import FallingEdge

from efgcn_tb.clock import CLK_PERIOD_NS

RTL = Path(__file__).resolve().parents[2] / "rtl" / "sv"
RUNS = Path(__file__).resolve().parents[2] / "sim_build" / "efgcn_requant" / "icarus"


def contract(acc: int, mult: int, shift: int, zp: int, bits: int) -> int:
    """q = clamp(((acc*M + 2^(S-1)) >> S) + zp, 0, 2^b - 1) in Python integers (exact at any
    width; >> on a negative int is the floor shift)."""
    q = ((acc * mult + (1 << (shift - 1))) >> shift) + zp
    return min(max(q, 0), (1 << bits) - 1)


def golden(acc: int, mult: int, shift: int, zp: int, bits: int) -> int | None:
    """efgcn.golden.quant.requantise where its int64 arithmetic is exact, else None."""
    if abs(acc) * mult + (1 << (shift - 1)) >= 1 << 62:
        return None
    from efgcn.golden.quant import requantise
    return int(requantise([acc], mult, shift, zp, bits)[0])


def stimulus(rng: random.Random, acc_w: int, mult: int, shift: int, zp: int, bits: int,
             n_random: int = 400) -> list[int]:
    lo, hi = -(1 << (acc_w - 1)), (1 << (acc_w - 1)) - 1
    vals = {lo, lo + 1, hi, hi - 1, 0, 1, -1}
    if mult > 0:
        top = (1 << bits) - 1
        # q crosses k at acc*M = (k - zp)*2^S - 2^(S-1): around every k near 0 .. top
        ks = list(range(-3, min(top, 40) + 4)) + list(range(max(0, top - 40), top + 4))
        for k in ks:
            t = (k - zp) * (1 << shift) - (1 << (shift - 1))
            c = t // mult
            vals.update(c + d for d in (-2, -1, 0, 1, 2))
    for _ in range(n_random):
        m = rng.randrange(acc_w)
        vals.add(rng.randrange(-(1 << m), 1 << m))
    out = sorted(v for v in vals if lo <= v <= hi)
    rng.shuffle(out)
    return out


def params() -> tuple[int, int, int, int, int]:
    e = os.environ
    return (int(e["PARAM_ACC_W"]), int(e["PARAM_MULT"]), int(e["PARAM_SHIFT"]),
            int(e["PARAM_ZP"]), int(e["PARAM_BITS"]))


@cocotb.test
async def requant_values(dut):
    """Boundary, half-point, clamp-threshold and random accumulators with a random clock
    enable: every q_o equals the contract (and golden requantise where it is exact)."""
    acc_w, mult, shift, zp, bits = params()
    assert len(dut.acc_i) == acc_w and len(dut.q_o) == bits, "built with other parameters"
    rng = random.Random(cocotb.RANDOM_SEED)
    Clock(dut.clk_i, CLK_PERIOD_NS, unit="ns").start()
    dut.en_i.value = 0
    dut.acc_i.value = 0
    await FallingEdge(dut.clk_i)         # past time 0: a failed range check has ended the run
    vals = stimulus(rng, acc_w, mult, shift, zp, bits)
    # no handshake to watch (a datapath); the run's length: one value per enabled cycle
    from efgcn_tb.watchdog import Watchdog
    Watchdog(dut.clk_i, CLK_PERIOD_NS, dut._log).bound(len(vals) * 5 // 4 + 4,
                                                       f"{len(vals)} values, en 80 %")
    stage1 = q_model = None              # the model of the two enabled register stages
    checked = golden_checked = 0
    i = 0
    while i < len(vals) or stage1 is not None:
        await FallingEdge(dut.clk_i)
        if q_model is not None:
            got = int(dut.q_o.value)
            assert got == q_model[1], (f"acc {q_model[0]}: q_o = {got}, contract "
                                       f"{q_model[1]} (ACC_W {acc_w}, M {mult}, S {shift}, "
                                       f"ZP {zp}, BITS {bits})")
            checked += 1
        en = rng.random() < 0.8
        acc = vals[i] if i < len(vals) else 0
        dut.acc_i.value = acc
        dut.en_i.value = int(en)
        if en:                           # the coming rising edge takes acc_i and advances
            if stage1 is not None:
                q = contract(stage1, mult, shift, zp, bits)
                g = golden(stage1, mult, shift, zp, bits)
                if g is not None:
                    assert g == q, f"golden requantise {g} != contract {q} for acc {stage1}"
                    golden_checked += 1
                q_model = (stage1, q)
            stage1 = acc if i < len(vals) else None
            i += 1
    await FallingEdge(dut.clk_i)
    assert q_model is not None and int(dut.q_o.value) == q_model[1]
    dut._log.info("%d values, %d output checks (%d also against golden requantise)",
                  len(vals), checked, golden_checked)


# ---- build/run conventions (efgcn_tb.cli and pytest) --------------------------------------
TYPICAL = {"ACC_W": 33, "MULT": 107374182, "SHIFT": 32, "ZP": 103, "BITS": 8}
SETS = {
    "typical": TYPICAL,                                             # conv1 of tiny-32
    "smallest": {"ACC_W": 2, "MULT": 1, "SHIFT": 1, "ZP": 0, "BITS": 1},
    "largest": {"ACC_W": 96, "MULT": (1 << 31) - 1, "SHIFT": 62, "ZP": (1 << 16) - 1,
                "BITS": 16},
    "mult0": {"ACC_W": 40, "MULT": 0, "SHIFT": 5, "ZP": 7, "BITS": 6},
    "sat6": {"ACC_W": 37, "MULT": 346346162, "SHIFT": 38, "ZP": 0, "BITS": 6},
}
# parameter -> (first illegal below, first illegal above) with the others from TYPICAL
REJECT = {"ACC_W": (1, 97), "SHIFT": (0, 63), "BITS": (0, 17), "MULT": (-1, 1 << 31),
          "ZP": (-1, 256)}


def sim_args(config: str | None = None) -> dict:
    """efgcn_tb.runner.run() arguments; `config` names a parameter set (SETS)."""
    name = config or "typical"
    return {"sources": [RTL / "efgcn_requant.sv"], "parameters": dict(SETS[name]),
            "config": f"requant-{name}"}


@pytest.mark.parametrize("sim,name", [
    ("verilator", "largest"),                 # >64-bit arithmetic in the Verilated model
    pytest.param("icarus", "typical", marks=pytest.mark.icarus),
    pytest.param("icarus", "smallest", marks=pytest.mark.icarus),
    pytest.param("icarus", "largest", marks=pytest.mark.icarus),
    pytest.param("icarus", "mult0", marks=pytest.mark.icarus),
    pytest.param("icarus", "sat6", marks=pytest.mark.icarus),
])
def test_efgcn_requant(sim, name):
    from efgcn_tb.runner import run
    run("efgcn_requant", test_module="test_efgcn_requant", sim=sim, **sim_args(name))


@pytest.mark.icarus
def test_efgcn_requant_rejects(capfd):
    """Each range check one step outside, below and above: the run must stop with the
    module's message (the edges are built and checked by test_efgcn_requant)."""
    from efgcn_tb.runner import SimFailure, run
    for p, (below, above) in REJECT.items():
        for v in (below, above):
            prm = dict(TYPICAL, **{p: v})
            with pytest.raises(SimFailure):
                run("efgcn_requant", test_module="test_efgcn_requant", sim="icarus",
                    sources=[RTL / "efgcn_requant.sv"], parameters=prm,
                    config=f"requant-bad-{p}{v}")
            out = capfd.readouterr()
            log = out.out + out.err
            for f in RUNS.glob(f"requant-bad-{p}{v}-*/results.xml"):
                log += f.read_text()
            # BITS = 0 already fails to elaborate (q_o[-1:0]): the compiler's error counts
            compiler = p == "BITS" and v == 0 and "error" in log
            assert f"efgcn_requant: {p} " in log or compiler, f"{p} = {v}: no range-check message"
