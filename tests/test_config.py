"""Configurations: derived values reproduce the paper's tables (supplementary Tables 2-3)."""
import dataclasses
import re
from fractions import Fraction
from pathlib import Path

import pytest

import efgcn.config
from efgcn.config import (EDGE_OFFSETS, PRESETS, SELF_SLOT, ConfigError, adj_bit, adj_offset,
                          get_config)
from efgcn.cli import main
from efgcn.nm_schedule import schedule
from efgcn.flops import param_count

# Supplementary "Selection of parallel multiplication strategy", TIME_WINDOW = 50 ms.
TABLE_TW50 = {  # variant: (m conv2..5), duration [us] conv2..5
    "s": ((8, 8, 1, 1), ("737.28", "737.28", "1474.56", "1474.56")),
    "b": ((8, 8, 2, 2), ("737.28", "737.28", "1474.56", "1474.56")),
    "l": ((8, 16, 2, 4), ("737.28", "737.28", "1474.56", "1474.56")),
}
# TIME_WINDOW = 100 ms, Large (max output dim): m = 1 everywhere.
TABLE_TW100_L = ((1, 1, 1, 1), ("1474.56", "2949.12", "737.28", "1474.56"))


@pytest.mark.parametrize("variant", ["s", "b", "l"])
def test_tw50_table(variant):
    cfg = get_config(f"{variant}-256-50ms")
    ms, durations = TABLE_TW50[variant]
    assert tuple(cfg.m(layer) for layer in (2, 3, 4, 5)) == ms
    assert tuple(cfg.sweep_us(layer) for layer in (2, 3, 4, 5)) == tuple(map(Fraction, durations))
    assert [cfg.size(layer) for layer in (2, 3, 4, 5)] == [64, 64, 32, 32]
    assert cfg.delta_t_us(2) == Fraction("781.25") and cfg.delta_t_us(4) == Fraction("1562.5")


def test_tw100_table():
    for variant in "sbl":
        cfg = get_config(f"{variant}-128-100ms")
        assert all(cfg.m(layer) == 1 for layer in (2, 3, 4, 5))
        assert cfg.delta_t_us(2) == 3125 and cfg.delta_t_us(5) == 6250
        assert cfg.delta_t_cycles(2) == 625_000
    cfg = get_config("l-128-100ms")
    ms, durations = TABLE_TW100_L
    assert tuple(cfg.sweep_us(layer) for layer in (2, 3, 4, 5)) == tuple(map(Fraction, durations))


def test_budget_rule_is_smallest_divisor():
    cfg = get_config("l-256-50ms")
    for layer in (2, 3, 4, 5):
        m = cfg.m(layer)
        assert cfg.sweep_cycles(layer) <= cfg.delta_t_cycles(layer)
        smaller = [d for d in range(1, m) if cfg.dim(layer) % d == 0]
        assert all(cfg.sweep_cycles(layer, d) > cfg.delta_t_cycles(layer) for d in smaller)


def test_required_presets_exist():
    for name in ["s-128-100ms", "b-128-100ms", "l-128-100ms", "s-256-50ms", "b-256-50ms",
                 "l-256-50ms", "s-128-100ms-6bit", "s-128-100ms-m2", "s-128-100ms-m4"]:
        assert name in PRESETS
    assert get_config("s-128-100ms-m4").m(2) == 4
    assert get_config("s-128-100ms-6bit").bits == (6,) * 5


def test_paper_cadence_and_widths():
    cfg = get_config("b-128-100ms")
    assert cfg.ii == 15 and round(cfg.events_per_second / 1e6, 1) == 13.3
    assert cfg.dims == (16, 32, 32, 64, 64)
    assert cfg.feature_mem(1) == {"depth": 1024, "width": 18 + 8 * 16, "blocks": 3, "style": "block"}
    assert get_config("b-256-50ms").feature_mem(2)["style"] == "ultra"
    # FM5 (4 x 4 words) goes to LUT RAM, on every preset; FM1-FM4 never do
    for name in PRESETS:
        fm = [get_config(name).feature_mem(b)["style"] for b in range(1, 6)]
        assert fm[4] == "distributed" and "distributed" not in fm[:4], (name, fm)


@pytest.mark.parametrize("variant,classes,total", [
    ("s", 2, 5202), ("b", 2, 10578), ("l", 2, 20178),
    ("s", 100, 55476), ("b", 100, 111028), ("l", 100, 220980)])
def test_parameter_counts_match_paper(variant, classes, total):
    assert param_count(get_config(f"{variant}-128-100ms"), classes)["total"] == total


def test_edge_offsets_and_adjacency_bits():
    assert len(EDGE_OFFSETS) == 29 and EDGE_OFFSETS[SELF_SLOT] == (0, 0)
    assert len(set(EDGE_OFFSETS)) == 29
    assert all(dx * dx + dy * dy <= 9 for dx, dy in EDGE_OFFSETS)
    assert sorted(EDGE_OFFSETS, key=lambda o: (o[1], o[0])) == list(EDGE_OFFSETS)
    assert adj_bit(0, 0, 0) == 4 and adj_bit(0, 0, 1) == 13
    assert all(adj_bit(*adj_offset(b)) == b for b in range(18))


def test_bad_configs_are_refused():
    base = get_config("b-128-100ms")
    with pytest.raises(ValueError, match="beta"):
        base.replace(beta=100)
    with pytest.raises(ValueError, match="m for conv2"):
        base.replace(m_override=(3, 1, 1, 1))
    with pytest.raises(ValueError, match="bits"):
        base.replace(bits=(8, 8, 5, 8, 8))
    with pytest.raises(KeyError, match="unknown configuration"):
        get_config("x-1")


def test_config_show_cli(capsys):
    assert main(["config", "show", "b-256-50ms"]) == 0
    out = capsys.readouterr().out
    for text in ("781.25", "737.28", "1474.56", "feature_mem2", "ultra", "13.33 M events/s"):
        assert text in out


def test_schedule_suffixes_follow_any_name():
    c = get_config("s-128-100ms-m4-ii8-skip-overlap")
    assert (c.ii, c.skip_empty, c.overlap, c.m(2)) == (8, True, True, 4)
    t = get_config("tiny-32-ii4")
    assert (t.ii, t.skip_empty, t.overlap, t.dims) == (4, False, False, get_config("tiny-32").dims)
    assert get_config("b-128-100ms").ii == 15 and not get_config("b-128-100ms").skip_empty
    sp = get_config("b-128-100ms-sparse-overlap")
    assert (sp.skip_offsets, sp.skip_empty, sp.overlap, sp.skip_level) == (True, False, True, 2)
    assert (get_config("tiny-32-skip").skip_level, get_config("tiny-32").skip_level) == (1, 0)
    with pytest.raises(ValueError, match="ii must be"):
        get_config("tiny-32-ii1")
    with pytest.raises(KeyError):
        get_config("tiny-32-fast")


# ---- configurations that cannot work are refused (issue 13) --------------------------------
def test_overloaded_config_is_refused_with_layer_and_load():
    # b-128-10ms: tick 78.125 us, conv2 delta_T = 4 ticks = 312.5 us = 62,500 cycles; with
    # m = 1 its dense sweep is 9*32*32^2 = 294,912 cycles: 471.9 % (m = 8 is the first
    # divisor of 32 within 62,500: 36,864). conv4: 9*64*16^2 = 147,456 vs 125,000, 118.0 %.
    with pytest.raises(ConfigError) as ei:
        get_config("b-128-10ms-m1")
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith("config 'b-128-10ms-m1': conv2 needs")
    for text in ("294,912 cycles per channel", "62,500 cycles (471.9 % load)", "m >= 8",
                 "conv4 needs", "147,456", "125,000 cycles (118.0 % load)", "m >= 2"):
        assert text in msg, text
    assert isinstance(ei.value, ValueError)
    # the derived m takes the budget rule's m = 8, 8, 2, 2 and is accepted
    assert [get_config("b-128-10ms").m(lyr) for lyr in (2, 3, 4, 5)] == [8, 8, 2, 2]
    # no m at all: L-256 at 5 ms, conv2 at m = dim still 9*64^2 = 36,864 > 15,625 cycles
    with pytest.raises(ConfigError, match=r"conv2 needs .*36,864 .*15,625 cycles "
                                          r"\(235.9 % load\); no m fits"):
        get_config("l-256-5ms")
    # the budget is on the sweep cost: one cycle over delta_T is refused, exactly at it is not
    # tiny-32: conv2 delta_T = 4 ticks of 100 us = 400 us; at 11.52 MHz that is 4,608
    # cycles, exactly its m = 1 sweep 9*8*8^2 = 4,608; one Hz less gives 4,607
    tiny = get_config("tiny-32").replace(m_override=(1,) * 4)
    ok = tiny.replace(clock_hz=11_520_000)
    assert (ok.delta_t_cycles(2), ok.sweep_cycles(2), ok.overloads()) == (4608, 4608, [])
    with pytest.raises(ConfigError, match=r"conv2 needs .*= 4,608 cycles per channel, "
                                          r"delta_T is 4,607 cycles \(100.0 % load\)"):
        tiny.replace(clock_hz=11_519_999)


def test_overload_escape_hatch_is_explicit_and_loud(capsys):
    cfg = get_config("b-128-10ms-m1", allow_overload=True)
    assert [p.split(" needs")[0] for p in cfg.overloads()] == ["conv2", "conv3", "conv4", "conv5"]
    assert cfg.replace(name="x").overloads() == cfg.overloads()          # kept by replace
    assert get_config("b-128-100ms").overloads() == []
    assert "allow_overload" not in dataclasses.asdict(cfg)              # not part of bundles
    with pytest.raises(ConfigError, match="beta"):                      # RTL checks still hold
        cfg.replace(beta=100)
    # no m fits: the hatch takes the fastest m (= dim) so the table can still be shown
    assert get_config("l-256-5ms", allow_overload=True).m(2) == 32
    assert main(["config", "show", "b-128-10ms-m1"]) != 0      # the CLI's user-error code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("efgcn: error: config 'b-128-10ms-m1'")
    assert main(["config", "show", "--allow-overload", "b-128-10ms-m1"]) == 0
    cap = capsys.readouterr()
    assert cap.err.count("WARNING") == 4 and "OVERLOADED" in cap.err and "471.9 %" in cap.err
    assert "471.9%" in cap.out                                          # the table's load


def test_named_presets_and_schedule_variants_are_accepted():
    assert len(PRESETS) == 12
    for name in PRESETS:
        for suffix in ("", "-ii8", "-ii4", "-skip", "-overlap", "-skip-overlap"):
            cfg = get_config(name + suffix)
            assert cfg.overloads() == [], name + suffix
    # -overlap: conv5 busy exceeds delta_T by the two-row lag (README) but the sweep fits
    c = get_config("l-256-50ms-overlap")
    assert c.sweep_cycles(5) == 294_912 and c.delta_t_cycles(5) == 312_500


def test_rtl_fatal_checks_are_mirrored():
    base = get_config("tiny-32")
    # out_serialise: DIM5 % 8
    with pytest.raises(ConfigError, match=r"config 'tiny-32': conv5 width \(DIM5\) 12 must be a "
                                          r"multiple of 8"):
        base.replace(dims=(8, 8, 8, 8, 12))
    with pytest.raises(ConfigError, match="DIM5"):
        base.replace(dims=(8, 8, 8, 8, 4))
    assert base.replace(dims=(8, 8, 8, 8, 24)).dim(5) == 24
    # u_async_conv: IN_DIM1 must be 1
    with pytest.raises(ConfigError, match="one input feature"):
        base.replace(in_features=2)
    # u_gg_normalise: TW = 2^28 us at BETA 32: TW_W = 29, ACC_W = 37, Q_W = 9, TCW = 11 bits,
    # which must exceed TICK_BITS
    long = base.replace(time_window_us=2 ** 28, tick_bits=10)
    assert long.tick_bits == 10
    with pytest.raises(ConfigError, match="11-bit tick counter"):
        base.replace(time_window_us=2 ** 28, tick_bits=11)
    # u_gg_normalise: 3*TW in a 32-bit SV int
    with pytest.raises(ConfigError, match="3\\*TW"):
        base.replace(time_window_us=800_000_000, tick_bits=3)
    # u_gg_edges / u_async_conv: II >= 2 (NM schedule and conv1 units); every accepted II gets
    # a power-of-two bank count below the smallest beta (32) and 1..30 conv1 units
    with pytest.raises(ConfigError, match="ii must be"):
        base.replace(ii=1)
    for ii in range(2, 256):
        nb = schedule(ii).banks
        assert nb & (nb - 1) == 0 and nb < 32 and 1 <= (29 + ii) // ii <= 30, ii


# How each RTL elaboration check ($fatal) is kept from firing on an accepted configuration:
# "config" = a Config check (test above or test_bad_configs_are_refused), "derived" = the
# value is computed from the configuration in one way that satisfies it, "bundle" = a
# quantised parameter (the bundle's checks), "local" = a module constant or a testbench
# parameter, not from the configuration. A new $fatal fails this test until it is classified.
FATALS = {
    "efgcn_axil_regs.sv": ["local", "local"],
    "efgcn_core_regs.sv": ["local"],                              # regmap fits the port
    "efgcn_fifo.sv": ["local", "config"],                       # FIFO_DEPTH power of two
    "efgcn_ram_dp.sv": ["derived", "derived"],
    "efgcn_requant.sv": ["config", "bundle", "bundle", "config", "bundle"],   # ACC_W, BITS
    "efgcn_top.sv": ["derived"],                                  # sizes, FM1/FM5 shapes
    "feature_mem.sv": ["derived", "derived"],
    "out_serialise.sv": ["config", "config"],                   # DIM5 % 8, BITS5 (ZP: bundle)
    "u_ac_unit.sv": ["config", "derived", "derived", "derived"],  # STEPS, hwgen widths, rows
    "u_async_conv.sv": ["config", "config", "config"],          # N_UNITS(II), IN_DIM1, DIM1
    "u_gg_edges.sv": ["config", "config", "derived", "derived"],
    "u_gg_nm_ram.sv": ["derived"],
    "u_gg_normalise.sv": ["config", "derived", "config", "config"],
    "u_maxpool.sv": ["derived"],
    "u_mp_rmw.sv": ["derived"],
    "u_sc_mac.sv": ["derived", "config"],
    "u_sync_conv.sv": ["config", "config", "config", "bundle", "config", "bundle",
                       "derived"],  # SKIP; PAIR from neuron_pairs
    "u_conv_record.sv": ["derived"],                              # FQ = the conv's group bits
    "u_proj_conv.sv": ["config", "config", "config", "bundle", "config", "derived",
                       "derived"],  # PH = hwgen.PROJ_PHASES; ACC_W = acc_bits > projections
    "u_sync_pool.sv": ["config", "config", "local"],
    "u_sync_stage.sv": ["local", "derived"],                      # L in 2..5 (efgcn_top)
}


def test_every_rtl_fatal_is_classified():
    rtl = Path(efgcn.config.__file__).resolve().parents[1] / "rtl" / "sv"
    found = {p.name: len(re.findall(r"\$fatal\s*\(", p.read_text()))
             for p in sorted(rtl.glob("*.sv")) if "$fatal" in p.read_text()}
    assert found == {k: len(v) for k, v in FATALS.items()}


def test_one_configuration_grammar(capsys):
    """Every configuration name in one grammar (efgcn.config.get_config): `-<b>bit` and
    `-m<k>` / `-m<k2>.<k3>.<k4>.<k5>` on any preset (as the RTL tests name theirs), then the
    schedule suffixes; the CLI takes the same names."""
    t = get_config("tiny-64-6bit")
    assert (t.name, t.bits, t.dims, t.beta) == ("tiny-64-6bit", (6,) * 5,
                                                PRESETS["tiny-64"].dims, 64)
    assert get_config("tiny-32-m2").m_override == (2, 2, 2, 2)
    assert get_config("tiny-64-m1.2.4.8").m_override == (1, 2, 4, 8)
    s = get_config("tiny-32-6bit-m2-skip-overlap")
    assert (s.bits, s.m_override, s.skip_empty, s.overlap) == ((6,) * 5, (2,) * 4, True, True)
    assert get_config("s-128-100ms-6bit") == PRESETS["s-128-100ms-6bit"]
    assert get_config("b-128-100ms-7bit").bits == (7,) * 5
    for bad in ("tiny-32-5bit", "tiny-32+6bit", "tiny-99-6bit", "tiny-32-m"):
        with pytest.raises(KeyError):
            get_config(bad)
    assert main(["config", "show", "tiny-64-6bit"]) == 0
    assert "tiny-64-6bit" in capsys.readouterr().out


def test_idle_quiet_is_the_rtl_formula():
    """efgcn.config's idle_quiet_cycles is efgcn_core_regs' IDLE_QUIET, on every preset."""
    sv = (Path(__file__).resolve().parents[1] / "rtl" / "sv" / "efgcn_core_regs.sv").read_text()
    expr = re.search(r"localparam int IDLE_QUIET = ([^;]+);", sv).group(1)
    for name in PRESETS:
        cfg = get_config(name)
        want = eval(expr.replace("/", "//"), {"BETA": cfg.beta, "II": cfg.ii})
        assert cfg.idle_quiet_cycles == want, name
