"""EFGCN in torch: Small / Base / Large for any class count, float and quantisation-aware.

Layers (paper, supplementary Table 1): conv1 (1+3 → 16) on the event graph, MaxPool 4×4×4,
conv2, conv3, MaxPool 2×2×2, conv4, conv5, PoolOut (4×4 spatial grid, max over the window's
four output grids, contracts §9), Linear 16·dim5 → classes. Every conv is a PointNetConv:
message = BN(Linear([x_j, pos_j − pos_i])), max over the incoming edges (self loop included),
ReLU. The BatchNorm is an affine map of the messages, so it folds exactly into W and b for
export whatever the sign of its scale; its batch statistics are those of all conv1 messages
(from the code histogram) and, in the pooled layers, of the self-loop messages (one per
vertex; the other messages differ from them only by an offset term).

The computation is arranged for speed, with results identical to the per-edge definition:

* conv1's input is the neighbour's polarity and the offset only, so all its messages are rows
  of a 234-row table (`graphs.code0_table`); pool1 is the max over a cell's events of the max
  over their messages, so conv1 + pool1 are one max over the distinct (cell, code) pairs, and
  the BatchNorm statistics come from the code histogram;
* in the pooled layers the position part of a message depends only on its adjacency bit:
  message = P[src] + U[bit] with P = x·W_fᵀ per vertex and U an 18-row table.

Two forward modes share the parameters:

* ``float``: real-valued activations, BatchNorm with batch statistics when training.
* ``qat``: fake quantisation that is *integer-exact*: BN folded with its running statistics,
  weights and biases rounded to the integers of the export, activations carried as their
  integer codes, accumulators exact integers, the requantisation computed with the golden
  formula in int64 (straight-through gradients). Requantisation is monotone, so it is applied
  after the max. The forward pass computes the very codes the golden model (and the hardware)
  computes from the exported bundle.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from efgcn.config import Config
from efgcn.model import quant as Q
from efgcn.model.graphs import ADJ_SELF_BIT, BIT_OFFSET, N_CODES0, GraphSet, code0_table

_CODE0 = code0_table()                                  # [234, (q, dx, dy, dt)]


# ---------------------------------------------------------------------------------------------
# Batches
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class TorchBatch:
    pv: torch.Tensor            # [P] pool1 vertex of each (vertex, conv1 code) pair
    pcode: torch.Tensor         # [P]
    hist0: torch.Tensor         # [N_CODES0] conv1 message-code counts of the batch (float)
    n1: int
    src1: torch.Tensor
    dst1: torch.Tensor
    bit1: torch.Tensor
    up1: torch.Tensor
    n2: int
    src2: torch.Tensor
    dst2: torch.Tensor
    bit2: torch.Tensor
    up2: torch.Tensor
    size: int
    labels: torch.Tensor

    def to(self, device) -> "TorchBatch":
        kw = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return TorchBatch(**{k: v.to(device, non_blocking=True) if torch.is_tensor(v) else v
                             for k, v in kw.items()})


def to_torch(gs: GraphSet) -> TorchBatch:
    def t(name):
        return torch.from_numpy(np.ascontiguousarray(gs.arrays[name], dtype=np.int64))
    return TorchBatch(t("pv"), t("pcode"),
                      torch.from_numpy(gs.hist0.sum(0).astype(np.float64)),
                      gs.count("v1"), t("src1"), t("dst1"), t("bit1"), t("up1"),
                      gs.count("v2"), t("src2"), t("dst2"), t("bit2"), t("up2"),
                      gs.n, torch.from_numpy(gs.labels.astype(np.int64)))


class _SegMax(torch.autograd.Function):
    """out = base, then out[index[e]] = max(out[index[e]], vals[e]) (row-wise). The gradient
    goes to every entry equal to the maximum (ties share it in full)."""

    @staticmethod
    def forward(ctx, base, vals, index):
        out = base.scatter_reduce(0, index[:, None].expand(-1, vals.shape[1]), vals, "amax",
                                  include_self=True)
        ctx.save_for_backward(out, base, vals, index)
        return out

    @staticmethod
    def backward(ctx, g):
        out, base, vals, index = ctx.saved_tensors
        gv = gb = None
        if ctx.needs_input_grad[1]:
            gv = torch.index_select(g, 0, index)
            gv.masked_fill_(vals != torch.index_select(out, 0, index), 0)
        if ctx.needs_input_grad[0]:
            gb = g.masked_fill(base != out, 0)
        return gb, gv, None


def seg_max(vals: torch.Tensor, index: torch.Tensor, n: int | None = None,
            base: torch.Tensor | None = None, fill: float = float("-inf")) -> torch.Tensor:
    if base is None:
        base = vals.new_full((n, vals.shape[1]), fill)
    if vals.shape[0] == 0:
        return base
    return _SegMax.apply(base, vals, index)


# ---------------------------------------------------------------------------------------------
# Layers
# ---------------------------------------------------------------------------------------------
class PointNetConv(nn.Module):
    """Linear over [x_j, pos_j − pos_i] then BatchNorm on the messages; max; ReLU."""

    def __init__(self, in_dim: int, out_dim: int):
        super().__init__()
        self.in_dim, self.out_dim = in_dim, out_dim
        self.lin = nn.Linear(in_dim + 3, out_dim)
        self.bn = nn.BatchNorm1d(out_dim, momentum=0.1)

    def folded(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(W, b) with the BatchNorm (running statistics) folded in."""
        inv = self.bn.weight / torch.sqrt(self.bn.running_var + self.bn.eps)
        return self.lin.weight * inv[:, None], (self.lin.bias - self.bn.running_mean) * inv + self.bn.bias

    def bn_affine(self, mean=None, var=None, count: float = 0.0):
        """(a, c) with BN(m) = a·m + c. Given batch statistics (training), they are used and
        the running statistics updated; otherwise the running ones."""
        bn = self.bn
        if mean is None:
            mean, var = bn.running_mean, bn.running_var
        else:
            with torch.no_grad():
                mom = bn.momentum
                unbiased = var * (count / max(count - 1.0, 1.0))
                bn.running_mean.mul_(1 - mom).add_(mom * mean.detach())
                bn.running_var.mul_(1 - mom).add_(mom * unbiased.detach())
                bn.num_batches_tracked += 1
        a = bn.weight / torch.sqrt(var + bn.eps)
        return a, bn.bias - a * mean


class EFGCN(nn.Module):
    """EFGCN for a configuration (dims, beta, bits) and a class count."""

    def __init__(self, cfg: Config, classes: int, spec: Q.QuantSpec | None = None,
                 dropout: float = 0.0):
        super().__init__()
        if cfg.in_features != 1:
            raise ValueError("EFGCN's conv1 input is the polarity: in_features must be 1")
        self.cfg, self.classes = cfg, classes
        self.spec = spec or Q.QuantSpec()
        self.convs = nn.ModuleList(PointNetConv(cfg.in_dim(l), cfg.dim(l)) for l in range(1, 6))
        self.head = nn.Linear(16 * cfg.dim(5), classes)
        self.dropout = nn.Dropout(dropout)
        self.register_buffer("amax", torch.zeros(5))         # observed activation ranges
        self.register_buffer("amin", torch.zeros(5))
        self.register_buffer("observed", torch.zeros((), dtype=torch.bool))
        code = torch.from_numpy(_CODE0)
        self.register_buffer("code0", code, persistent=False)                 # [234, 4]
        x0 = torch.stack([Q.pol_value(self.spec, code[:, 0]), code[:, 1].float(),
                          code[:, 2].float(), -code[:, 3].float()], 1)
        self.register_buffer("x0", x0, persistent=False)                      # float inputs
        off = torch.from_numpy(BIT_OFFSET)
        self.register_buffer("bit_off", torch.stack([off[:, 0], off[:, 1], -off[:, 2]], 1).float(),
                             persistent=False)                                # [18, 3]
        for l in range(1, 6):
            Q.check_exact_bound(cfg.in_dim(l), cfg.bits[l - 1])
        # cross-rank reductions of a data-parallel run (efgcn.model.distributed.Sync): batch
        # statistics and observed ranges of the global batch; None in one process
        self.sync = None

    # ---- bookkeeping ----------------------------------------------------------------------
    def param_count(self) -> int:
        """Weights and biases of the exported model (BatchNorm folded): the paper's count."""
        n = sum(c.lin.weight.numel() + c.lin.bias.numel() for c in self.convs)
        return n + self.head.weight.numel() + self.head.bias.numel()

    def observe(self, layer: int, amax, amin=None) -> None:
        i = layer - 1
        amax = float(amax)
        if self.sync is not None:          # the global batch's range (every rank calls both)
            amax = self.sync.max(amax)
            amin = self.sync.min(float("inf") if amin is None else float(amin))
            amin = None if amin == float("inf") else amin
        amin = 0.0 if amin is None else min(float(amin), 0.0)
        if not bool(self.observed) or float(self.amax[i]) == 0.0:
            self.amax[i], self.amin[i] = amax, amin
        else:
            e = self.spec.ema
            self.amax[i] = e * self.amax[i] + (1 - e) * amax
            self.amin[i] = e * self.amin[i] + (1 - e) * amin

    def reset_observers(self) -> None:
        self.amax.zero_()
        self.amin.zero_()
        self.observed.fill_(False)

    # ---- float forward --------------------------------------------------------------------
    def forward(self, b: TorchBatch, mode: str = "float", observe: bool = False,
                codes: dict | None = None) -> torch.Tensor:
        if mode == "qat":
            return self.forward_qat(b, observe=observe, codes=codes)
        if mode != "float":
            raise ValueError(f"mode must be 'float' or 'qat', got {mode!r}")
        watch = observe and self.spec.zero_point == "messages"
        train = self.training
        ties = []                          # the cross-rank sums (see _tie)
        # conv1 + pool1 over the 234-row message table
        c1 = self.convs[0]
        t = self.x0 @ c1.lin.weight.T + c1.lin.bias                       # [234, 16]
        if train:
            w = b.hist0.to(t.dtype)
            if self.sync is not None:       # integer counts: the global statistics exactly
                w = self.sync.sum(w)
            cnt = float(w.sum())
            mean = (w @ t) / max(cnt, 1.0)
            var = (w @ (t - mean) ** 2) / max(cnt, 1.0)
            a, c = c1.bn_affine(mean, var, cnt)
        else:
            a, c = c1.bn_affine()
        t = t * a + c
        msg = torch.index_select(t, 0, b.pcode)
        x = torch.relu(seg_max(msg, b.pv, b.n1))                           # pool1 vertices
        if observe:
            self._observe_float(1, x, msg if watch else None)
        if codes is not None:
            codes["pool1"] = x.detach()
        for layer in (2, 3, 4, 5):
            lv = 1 if layer < 4 else 2
            if layer == 4:
                x = seg_max(x, b.up1, b.n2)                                  # pool2
                if codes is not None:
                    codes["pool2"] = x.detach()
            src, dst, bit = (b.src1, b.dst1, b.bit1) if lv == 1 else (b.src2, b.dst2, b.bit2)
            conv = self.convs[layer - 1]
            w = conv.lin.weight
            p = x @ w[:, :conv.in_dim].T                                    # [N, out]
            u = self.bit_off @ w[:, conv.in_dim:].T + conv.lin.bias         # [18, out]
            if train:   # statistics of the self-loop messages P + U[self] (one per vertex)
                if self.sync is None:
                    mean = p.mean(0)
                    var = (p * p).mean(0) - mean * mean
                    cnt = float(p.shape[0])
                else:                       # the global batch's: sums over the ranks
                    k = p.shape[1]
                    s = self.sync.sum(torch.cat([p.sum(0), (p * p).sum(0),
                                                 p.new_full((1,), float(p.shape[0]))]))
                    ties.append(s)
                    cnt = float(s[-1].detach())
                    mean = s[:k] / max(cnt, 1.0)
                    var = s[k:2 * k] / max(cnt, 1.0) - mean * mean
                a, c = conv.bn_affine(mean + u[ADJ_SELF_BIT], var, cnt)
            else:
                a, c = conv.bn_affine()
            pa, ua = p * a, u * a + c                                       # BN folded in
            m_self = pa + ua[ADJ_SELF_BIT]
            m_ns = torch.index_select(pa, 0, src) + torch.index_select(ua, 0, bit)
            x = torch.relu(seg_max(m_ns, dst, base=m_self))
            if observe:
                self._observe_float(layer, x, torch.cat([m_self, m_ns]) if watch else None)
            if codes is not None:
                codes[f"conv{layer}"] = x.detach()
        if observe:
            self.observed.fill_(True)
        z = seg_max(x, b.up2, 16 * b.size, fill=0.0).reshape(b.size, 16 * x.shape[1])
        if codes is not None:
            codes["z"] = z.detach()
        return self._tie(self.head(self.dropout(z)), ties)

    def _observe_float(self, layer, x, msgs):
        with torch.no_grad():
            self.observe(layer, x.max() if x.numel() else 0.0,
                         msgs.min() if msgs is not None and msgs.numel() else None)

    # ---- quantisation-aware forward -------------------------------------------------------
    def layer_quant_act(self, layer: int) -> tuple[float, int]:
        if not bool(self.observed):
            raise RuntimeError("activation ranges not observed: calibrate before QAT/export")
        return Q.act_params(float(self.amax[layer - 1]), float(self.amin[layer - 1]),
                            self.cfg.bits[layer - 1])

    def layer_quant(self, layer: int) -> dict:
        """Scales, zero points and integer parameters of conv `layer` as exported: the single
        definition used by the QAT forward and by `efgcn.model.export`."""
        bits = self.cfg.bits[layer - 1]
        conv = self.convs[layer - 1]
        if layer == 1:
            unit = Q.conv1_unit(bits)
            s_in, zp_in = 1.0 / unit, 0
            pos = (0, unit, 2 * unit, 3 * unit)
        else:
            s_in, zp_in = self.layer_quant_act(layer - 1)
            pos = (0, int(min(255, max(1, round(1.0 / s_in)))))
        s_out, zp_out = self.layer_quant_act(layer)
        w, bias = conv.folded()
        s_w = Q.weight_scale(w, bits)
        mult, shift = Q.multiplier(s_w * s_in / s_out)
        return {"bits": bits, "s_in": s_in, "zp_in": zp_in, "s_out": s_out, "zp_out": zp_out,
                "s_w": s_w, "w": Q.quant_weight(w, s_w, bits), "b": Q.quant_bias(bias, s_w * s_in),
                "mult": mult, "shift": shift, "pos_code": pos, "dt_code": pos}

    def pol_code(self) -> tuple[int, int]:
        return Q.pol_code(self.spec, Q.conv1_unit(self.cfg.bits[0]))

    def head_quant(self) -> dict:
        s5, zp5 = self.layer_quant_act(5)
        s_w = Q.weight_scale(self.head.weight, self.spec.head_bits)
        return {"s_w": s_w, "s_in": s5, "zp_in": zp5, "bits": self.spec.head_bits,
                "w": Q.quant_weight(self.head.weight, s_w, self.spec.head_bits),
                "b": Q.quant_bias(self.head.bias, s_w * s5)}

    def _conv1_codes(self, lq) -> torch.Tensor:
        """[234, 4] integer conv1 inputs: [pol_code(q), pos1(dx), pos1(dy), -pos1t(dt)]."""
        pc = torch.tensor(self.pol_code(), dtype=torch.float32, device=self.code0.device)
        tab = torch.tensor(lq["pos_code"], dtype=torch.float32, device=self.code0.device)
        dtt = torch.tensor(lq["dt_code"], dtype=torch.float32, device=self.code0.device)
        c = self.code0
        return torch.stack([pc[c[:, 0]], Q.signed_code(tab, c[:, 1]), Q.signed_code(tab, c[:, 2]),
                            -dtt[c[:, 3]]], 1)

    def forward_qat(self, b: TorchBatch, observe: bool = False, codes: dict | None = None,
                    exact_head: bool | None = None) -> torch.Tensor:
        """Integer-exact fake quantisation. Returns real-valued logits (s_w·s_in × the integer
        logits). `codes`, when a dict, receives every stage's integer codes."""
        watch = observe and self.spec.zero_point == "messages"
        lq = self.layer_quant(1)
        acc_t = self._conv1_codes(lq) @ lq["w"].T                           # [234, 16] exact
        msg = torch.index_select(acc_t, 0, b.pcode)
        acc = seg_max(msg, b.pv, b.n1)                                      # pool1 max of acc
        if observe:
            self._observe_qat(1, lq, acc, msg if watch else None)
        q = self._requant(acc, lq)
        if codes is not None:
            codes["pool1"] = q.detach()
        for layer in (2, 3, 4, 5):
            lv = 1 if layer < 4 else 2
            if layer == 4:
                q = seg_max(q, b.up1, b.n2)
                if codes is not None:
                    codes["pool2"] = q.detach()
            src, dst, bit = (b.src1, b.dst1, b.bit1) if lv == 1 else (b.src2, b.dst2, b.bit2)
            lq = self.layer_quant(layer)
            d_in = self.convs[layer - 1].in_dim
            w = lq["w"]
            p = (q - lq["zp_in"]) @ w[:, :d_in].T                           # exact integers
            code = lq["pos_code"][1]
            u = (self.bit_off * code) @ w[:, d_in:].T                        # [18, out]
            m_ns = torch.index_select(p, 0, src) + torch.index_select(u, 0, bit)
            acc = seg_max(m_ns, dst, base=p + u[ADJ_SELF_BIT])
            if observe:
                self._observe_qat(layer, lq, acc, torch.cat([p, m_ns]) if watch else None)
            q = self._requant(acc, lq)
            if codes is not None:
                codes[f"conv{layer}"] = q.detach()
        if observe:
            self.observed.fill_(True)
        hq = self.head_quant()
        z = seg_max(q, b.up2, 16 * b.size, fill=float(hq["zp_in"]))
        z = z.reshape(b.size, 16 * q.shape[1])
        if codes is not None:
            codes["z"] = z.detach()
        zc = self.dropout(z - hq["zp_in"])
        if exact_head or (exact_head is None and not torch.is_grad_enabled()):
            logits = zc.double() @ hq["w"].double().T + hq["b"].double()
        else:
            logits = zc @ hq["w"].T + hq["b"]
        return self._tie((logits * (hq["s_w"] * hq["s_in"])).float(), [])

    def _tie(self, out: torch.Tensor, ties: list) -> torch.Tensor:
        """A data-parallel rank whose share of a batch is empty (a last batch smaller than
        the ranks) must still join every collective of the backward pass: its logits get
        0 x (the cross-rank sums and every parameter), which changes no value and no
        gradient but connects them all. One process: `out` itself."""
        if self.sync is None or not self.training or not torch.is_grad_enabled():
            return out
        zero = sum(t.sum() for t in ties) + sum(q.sum() for q in self.parameters())
        return out + 0.0 * zero

    def _requant(self, acc_nobias, lq) -> torch.Tensor:
        """max(zp, requantise(acc + b)) with exact integer arithmetic (monotone, so after max)."""
        acc = acc_nobias.double() + lq["b"].double()
        q = Q.requantise_ste(acc, lq["mult"], lq["shift"], lq["zp_out"], lq["bits"])
        return torch.clamp_min(q.float(), lq["zp_out"])

    def _observe_qat(self, layer, lq, acc, msgs):
        with torch.no_grad():
            sc = lq["s_w"] * lq["s_in"]
            b = lq["b"]
            amax = (acc + b).max() * sc if acc.numel() else 0.0
            amin = ((msgs + b).min() * sc) if msgs is not None and msgs.numel() else None
            self.observe(layer, amax, amin)


def build_model(cfg: Config, classes: int, spec: Q.QuantSpec | None = None,
                dropout: float = 0.0) -> EFGCN:
    return EFGCN(cfg, classes, spec, dropout)
