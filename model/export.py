"""Quantised bundles from a trained model: the torch side (format: docs/bundle-format.md).

`quant_params` reads the integers out of a calibrated EFGCN; `export_bundle` writes them with
the one bundle writer, `efgcn.bundle.write_bundle`. Reading, checking and running bundles
lives in the torch-free `efgcn.bundle`; its names are re-exported here so older imports
(`from efgcn.model.export import load_bundle`) keep working.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from efgcn.bundle import (ARRAYS, FORMAT, MANIFEST, VERSION, Bundle,  # noqa: F401 (re-exported)
                          BundleError, bundle_to_hw, config_from_dict, config_to_dict, hw_config,
                          load_bundle, write_bundle)
from efgcn.golden.quant import HeadParams, LayerParams, QuantParams


# ---------------------------------------------------------------------------------------------
# From a trained model
# ---------------------------------------------------------------------------------------------
@torch.no_grad()
def quant_params(model) -> QuantParams:
    """The golden model's parameters of a calibrated EFGCN (same integers as its QAT forward)."""
    layers = []
    for layer in range(1, 6):
        lq = model.layer_quant(layer)
        layers.append(LayerParams(lq["w"].cpu().numpy().astype(np.int64),
                                  lq["b"].cpu().numpy().astype(np.int64), int(lq["mult"]),
                                  int(lq["shift"]), int(lq["zp_out"]), int(lq["bits"]),
                                  tuple(int(v) for v in lq["pos_code"]),
                                  tuple(int(v) for v in lq["dt_code"])))
    hq = model.head_quant()
    head = HeadParams(hq["w"].cpu().numpy().astype(np.int64), hq["b"].cpu().numpy().astype(np.int64))
    qp = QuantParams(layers, tuple(int(v) for v in model.pol_code()), head)
    qp.check(model.cfg)
    return qp


@torch.no_grad()
def export_bundle(model, path, class_names=None, meta: dict | None = None) -> Path:
    """Write the bundle folder `path` (created or replaced) and return it."""
    qp = quant_params(model)
    scales = []
    for i in range(1, 6):
        lq = model.layer_quant(i)
        scales.append({"scale_in": lq["s_in"], "scale_out": lq["s_out"], "scale_w": lq["s_w"]})
    hq = model.head_quant()
    return write_bundle(path, model.cfg, qp, polarity_coding=model.spec.pol,
                        classes=int(model.classes), class_names=class_names,
                        zero_point_mode=model.spec.zero_point, layer_scales=scales,
                        head_bits=hq["bits"],
                        head_scales={"scale_in": hq["s_in"], "scale_w": hq["s_w"],
                                     "logit_scale": hq["s_w"] * hq["s_in"]},
                        meta=meta)
