"""Configurations: derived values reproduce the paper's tables (supplementary Tables 2-3)."""
from fractions import Fraction

import pytest

from efgcn.config import EDGE_OFFSETS, PRESETS, SELF_SLOT, adj_bit, adj_offset, get_config
from efgcn.cli import main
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
    with pytest.raises(ValueError, match="ii must be"):
        get_config("tiny-32-ii1")
    with pytest.raises(KeyError):
        get_config("tiny-32-fast")
