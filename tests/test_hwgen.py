"""efgcn.hwgen: the conv2..5 weight ROM files decode back to the quantised parameters; the
register map (efgcn.regmap) in efgcn_cfg_pkg and in docs/rtl-interfaces.md."""
import numpy as np
import pytest

from efgcn.config import get_config
from efgcn.golden.quant import random_params
from efgcn.hwgen import (PROJ_PHASES, const_rom_text, generate, proj_rom_text, rom_files,
                         weight_rom_text)


def _signed(v: int, bits: int) -> int:
    return v - (1 << bits) if v >> (bits - 1) else v


def _decode(text: str, k: int, m: int):
    """Weights [dim][k] and biases [dim] from a ROM file, by the documented layout."""
    lw = 9 * k + 32
    ws, bs = [], []
    for line in text.split():
        word = int(line, 16)
        assert word >> (lw * m) == 0, "a ROM word is wider than M lines"
        for i in range(m):
            ln = (word >> (lw * i)) & ((1 << lw) - 1)
            ws.append([_signed((ln >> (9 * j)) & 0x1FF, 9) for j in range(k)])
            bs.append(_signed(ln >> (9 * k), 32))
    return np.array(ws), np.array(bs)


@pytest.mark.parametrize("m", [1, 2, 4, 8])
def test_weight_rom_decodes_to_the_parameters(m):
    cfg = get_config("tiny-32")
    lp = random_params(cfg, 3).layers[2]          # conv3: 8 + 3 inputs, 8 outputs
    text = weight_rom_text(lp, m)
    assert len(text.splitlines()) == lp.dim // m
    w, b = _decode(text, lp.weight.shape[1], m)
    assert np.array_equal(w, lp.weight) and np.array_equal(b, lp.bias)


def test_weight_rom_rejects_m_not_dividing_dim():
    lp = random_params(get_config("tiny-32"), 3).layers[2]
    with pytest.raises(ValueError, match="divide"):
        weight_rom_text(lp, 3)


def test_generate_writes_the_rom_for_the_configured_m(tmp_path):
    cfg = get_config("s-128-100ms-m4")
    qp = random_params(cfg, 1)
    generate(cfg, tmp_path, params=qp)
    for layer in (2, 3, 4, 5):
        text = (tmp_path / f"conv{layer}_w.mem").read_text()
        lp = qp.layers[layer - 1]
        w, b = _decode(text, lp.weight.shape[1], cfg.m(layer))
        assert np.array_equal(w, lp.weight) and np.array_equal(b, lp.bias)


@pytest.mark.parametrize("m", [1, 2, 8])
def test_proj_roms_decode_to_the_parameters(m):
    """u_proj_conv's ROMs by their documented layout (rtl/sv/u_proj_conv.sv "Weights"): the
    feature weights per (group, phase), zero past IN_DIM, and per (group, column) the 6
    message constants of golden message_constants plus the absent cell's -zp_in * sum_f W."""
    from efgcn.golden.layers import message_constants
    cfg = get_config("tiny-64")
    qp = random_params(cfg, 3)
    lp, zp_in, acc_w = qp.layers[1], qp.zp_in(2), cfg.acc_bits(2)   # conv2: 16 + 3 -> 8
    d_in = lp.weight.shape[1] - 3
    tp = -(-d_in // PROJ_PHASES)
    lines = [int(x, 16) for x in proj_rom_text(lp, m).split()]
    assert len(lines) == lp.dim // m * PROJ_PHASES
    for n, word in enumerate(lines):
        g, p = divmod(n, PROJ_PHASES)
        for i in range(m):
            for t in range(tp):
                f = p * tp + t
                want = int(lp.weight[g * m + i, f]) if f < d_in else 0
                assert _signed((word >> (9 * (tp * i + t))) & 0x1FF, 9) == want
    consts = message_constants(lp)
    lines = [int(x, 16) for x in const_rom_text(lp, m, zp_in, acc_w).split()]
    assert len(lines) == lp.dim // m * 3
    for n, word in enumerate(lines):
        g, k = divmod(n, 3)
        dxi = (1, 0, 2)[k]
        for i in range(m):
            o = g * m + i
            got = [_signed((word >> (acc_w * (7 * i + j))) & ((1 << acc_w) - 1), acc_w)
                   for j in range(7)]
            assert got[:6] == [int(consts[9 * (j % 2) + 3 * (j // 2) + dxi, o]) for j in range(6)]
            assert got[6] == -zp_in * int(lp.weight[o, :d_in].sum())


def test_generate_writes_the_proj_roms_only_for_proj(tmp_path):
    for name, n in (("tiny-32", 4), ("tiny-32-proj", 12)):
        cfg = get_config(name)
        generate(cfg, tmp_path / name, params=random_params(cfg, 1))
        assert len(rom_files(cfg)) == n
        assert sorted(p.name for p in (tmp_path / name).glob("*.mem")) == sorted(rom_files(cfg))


# ---- register map (efgcn.regmap -> efgcn_cfg_pkg) -------------------------------------------
def _sv_params(text: str) -> dict[str, int]:
    """`parameter int NAME = v;` and `parameter logic [..] NAME = W'hX;` of a package."""
    import re
    out = {}
    for m in re.finditer(r"parameter (?:int|logic \[\d+:0\]) (\w+) = (?:(\d+)'h([0-9a-f]+)|(-?\d+));",
                         text):
        out[m.group(1)] = int(m.group(3), 16) if m.group(3) else int(m.group(4))
    return out


def test_cfg_package_carries_the_register_map(tmp_path):
    from efgcn import regmap
    pkg = generate(get_config("tiny-32"), tmp_path)[0]
    p = _sv_params(pkg.read_text())
    # spot values written down by hand from docs/rtl-interfaces.md (not from the table)
    assert p["REGMAP_ADDR_W"] == 6 and p["REGMAP_CORE_ID"] == 0xEFC0_0002
    assert (p["REG_ID"], p["REG_EVENTS_IN_LO"], p["REG_EVENTS_IN_HI"]) == (0x00, 0x02, 0x03)
    assert (p["REG_GRIDS_OUT_LO"], p["REG_OVERRUN_OUT_HI"], p["REG_STATUS"], p["REG_CTRL"],
            p["REG_CNT_PRESET_HI"]) == (0x0C, 0x19, 0x1B, 0x1C, 0x1E)
    assert p["REGMAP_RD"] == (1 << 0x1F) - 1                # words 0x00..0x1E, nothing above
    assert p["REGMAP_WR"] == 0b111 << 0x1C                  # CTRL, CNT_PRESET_LO/HI only
    assert (p["N_CNT"], p["CNT_W"], p["REG_CNT_BASE"]) == (12, 64, 2)
    assert (p["CTRL_CLEAR_OVERRUN_FLAGS"], p["CTRL_SNAPSHOT"], p["CTRL_CLEAR_COUNTERS"],
            p["CTRL_PRESET_COUNTERS"]) == (0, 1, 2, 3)
    # and every word and counter of the table, nothing else
    assert {k[4:]: v for k, v in p.items() if k.startswith("REG_") and k != "REG_CNT_BASE"} \
        == regmap.WORDS
    assert [k[4:] for k in sorted((k for k in p if k.startswith("CNT_") and k != "CNT_W"),
                                  key=p.get)] == list(regmap.COUNTERS)
    for name in regmap.COUNTERS:       # the RTL's counter decode: LO/HI pairs in CNT_ order
        assert p[f"REG_{name}_LO"] == p["REG_CNT_BASE"] + 2 * p[f"CNT_{name}"]
        assert p[f"REG_{name}_HI"] == p[f"REG_{name}_LO"] + 1


def test_register_map_is_in_every_configuration_package():
    from efgcn.config import PRESETS
    from efgcn.hwgen import package_text, regmap_lines
    want = regmap_lines()
    for name, cfg in PRESETS.items():
        lines = package_text(cfg).splitlines()
        i = lines.index(want[0])
        assert lines[i:i + len(want)] == want, name


def test_docs_register_table_is_the_generated_one():
    """docs/rtl-interfaces.md holds efgcn.regmap.markdown_table() verbatim."""
    from pathlib import Path
    from efgcn import regmap
    doc = (Path(__file__).resolve().parents[1] / "docs" / "rtl-interfaces.md").read_text()
    assert regmap.markdown_table() in doc, \
        "docs/rtl-interfaces.md: paste efgcn.regmap.markdown_table() as the register table"


def test_counters_do_not_wrap_in_years():
    """64-bit counters at one count per cycle of a 250 MHz clock (faster than any event
    rate the core takes: 13.3 M/s at II = 15, 50 M/s at II = 4)."""
    from efgcn import regmap
    year = 365.25 * 24 * 3600
    assert regmap.COUNTER_MOD / 250e6 / year > 2000
    assert regmap.COUNTER_MOD / 50e6 / year > 10000


def test_a_failing_generate_leaves_the_old_files_intact(tmp_path, monkeypatch):
    """Every text is made before anything is written: a failure (here conv5's ROM) must not
    leave new conv2..4 files beside the old conv5 one (a mixed model)."""
    from efgcn import hwgen
    cfg = get_config("tiny-32")
    generate(cfg, tmp_path, random_params(cfg, 1))
    old = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    real = hwgen.weight_rom_text

    def conv5_fails(lp, m):
        if lp is new.layers[4]:
            raise ValueError("conv5: injected failure")
        return real(lp, m)

    new = random_params(cfg, 2)
    monkeypatch.setattr(hwgen, "weight_rom_text", conv5_fails)
    with pytest.raises(ValueError, match="injected"):
        generate(cfg, tmp_path, new)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old
    monkeypatch.setattr(hwgen, "weight_rom_text", real)
    generate(cfg, tmp_path, new)
    assert (tmp_path / "conv2_w.mem").read_bytes() != old["conv2_w.mem"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(old)      # no temp folder left
    assert all(p.stat().st_mode & 0o777 == 0o644 for p in tmp_path.iterdir())
