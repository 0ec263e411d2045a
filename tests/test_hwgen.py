"""efgcn.hwgen: the conv2..5 weight ROM files decode back to the quantised parameters."""
import numpy as np
import pytest

from efgcn.config import get_config
from efgcn.golden.quant import random_params
from efgcn.hwgen import generate, weight_rom_text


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
