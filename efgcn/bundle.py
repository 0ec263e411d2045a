"""Quantised model bundles without torch: the one writer, the reader and its checks, the
hardware files (format: docs/bundle-format.md).

A bundle is a folder holding `manifest.json` (format, version, configuration, classes,
integer constants per layer, informative scales, the SHA-256 of the arrays) and `params.npz`
(the integer weight and bias arrays). `write_bundle` is the only code that writes one (the
trained model's export and the reference import both call it); `load_bundle` checks
everything and returns the `efgcn.golden.quant.QuantParams` the golden model runs. Reading
or running a bundle needs numpy only.
"""
from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from efgcn.config import Config
from efgcn.fileio import atomic_write
from efgcn.golden.quant import HeadParams, LayerParams, QuantParams

FORMAT = "efgcn-bundle"
VERSION = 1
MANIFEST, ARRAYS = "manifest.json", "params.npz"
_CFG_FIELDS = {f.name: str(f.type) for f in dataclasses.fields(Config)}

# Stored dtypes (docs/bundle-format.md, "params.npz"): the first is what the writer uses when
# the values fit; the others are what a reader accepts.
ARRAY_DTYPES = {"conv_weight": ("int16",), "conv_bias": ("int32",),
                "head_weight": ("int16", "int32"), "head_bias": ("int32", "int64")}
INT64_MAX = (1 << 63) - 1


class BundleError(ValueError):
    """A bundle that cannot be read or written (the message names the file and field)."""


@dataclasses.dataclass
class Bundle:
    manifest: dict
    params: QuantParams
    cfg: Config

    @property
    def classes(self) -> int:
        return int(self.manifest["classes"])

    @property
    def class_names(self) -> list[str]:
        return list(self.manifest.get("class_names") or [str(i) for i in range(self.classes)])


# ---------------------------------------------------------------------------------------------
# Configuration <-> JSON
# ---------------------------------------------------------------------------------------------
def config_to_dict(cfg: Config) -> dict:
    d = dataclasses.asdict(cfg)
    for k, v in d.items():
        if isinstance(v, tuple):
            d[k] = list(v)
    return d


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _field_ok(annotation: str, v) -> bool:
    """Does JSON value v fit a Config field annotated `annotation` (a string: the module uses
    postponed annotations)? Only the shapes Config uses: str, bool, int, tuple[int, ...],
    optionally `| None`."""
    if v is None:
        return "None" in annotation
    if annotation.startswith("tuple"):
        return isinstance(v, list) and all(_is_int(x) for x in v)
    if annotation.startswith("bool"):
        return isinstance(v, bool)
    if annotation.startswith("int"):
        return _is_int(v)
    if annotation.startswith("str"):
        return isinstance(v, str)
    return False


def config_from_dict(d: dict, where: str = "configuration") -> Config:
    if not isinstance(d, dict):
        raise BundleError(f"{where}: must be an object, got {type(d).__name__}")
    unknown = set(d) - set(_CFG_FIELDS)
    if unknown:
        raise BundleError(f"{where} has unknown fields {sorted(unknown)}")
    for k, v in d.items():
        if not _field_ok(_CFG_FIELDS[k], v):
            raise BundleError(f"{where}.{k}: {v!r} is not of type {_CFG_FIELDS[k]}")
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
    try:
        return Config(**kw)
    except (TypeError, ValueError) as exc:
        raise BundleError(f"{where}: {exc}") from None


# ---------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------
def _stored(name: str, a: np.ndarray, kind: str) -> np.ndarray:
    """`a` as the narrowest allowed dtype of `kind` that holds it; refuses values none holds
    (an astype would wrap them silently)."""
    a = np.asarray(a)
    for t in ARRAY_DTYPES[kind]:
        info = np.iinfo(t)
        if a.size == 0 or (int(a.min()) >= info.min and int(a.max()) <= info.max):
            return a.astype(t)
    raise BundleError(f"{name}: values {int(a.min())}..{int(a.max())} do not fit "
                      f"{' or '.join(ARRAY_DTYPES[kind])} (docs/bundle-format.md)")


def write_bundle(path, cfg: Config, params: QuantParams, *, polarity_coding: str,
                 classes: int | None = None, class_names=None, zero_point_mode: str = "relu",
                 layer_scales: list[dict] | None = None, head_bits: int | None = None,
                 head_scales: dict | None = None, meta: dict | None = None) -> Path:
    """Write the bundle folder `path` (created; its two files replaced atomically) and return it.

    `layer_scales[l]` / `head_scales` hold the informative real-valued scales (`scale_in`,
    `scale_out`, `scale_w`; head: `scale_in`, `scale_w`, `logit_scale`), null when absent.
    `head_bits` defaults to the width the head weights need. Checks the parameters against
    `cfg` and the integer ranges of the format first, so a written bundle always loads."""
    if params.head is None:
        raise BundleError(f"{path}: a bundle needs a head")
    try:
        params.check(cfg)
    except ValueError as exc:
        raise BundleError(f"{path}: {exc}") from None
    h = params.head
    classes = int(h.weight.shape[0]) if classes is None else int(classes)
    if class_names is not None and len(class_names) != classes:
        raise BundleError(f"{path}: {len(class_names)} class names for {classes} classes")
    arrays, layers = {}, []
    for i, lp in enumerate(params.layers, start=1):
        arrays[f"conv{i}_weight"] = _stored(f"conv{i}_weight", lp.weight, "conv_weight")
        arrays[f"conv{i}_bias"] = _stored(f"conv{i}_bias", lp.bias, "conv_bias")
        sc = (layer_scales or [{}] * 5)[i - 1]
        layers.append({"name": f"conv{i}", "in_dim": int(lp.weight.shape[1] - 3),
                       "dim": int(lp.dim), "bits": int(lp.bits), "mult": int(lp.mult),
                       "shift": int(lp.shift), "zp_in": 0 if i == 1 else params.zp_in(i),
                       "zp_out": int(lp.zp_out), "pos_code": [int(v) for v in lp.pos_code],
                       "dt_code": [int(v) for v in lp.dt_code],
                       "scale_in": sc.get("scale_in"), "scale_out": sc.get("scale_out"),
                       "scale_w": sc.get("scale_w")})
    arrays["head_weight"] = _stored("head_weight", h.weight, "head_weight")
    arrays["head_bias"] = _stored("head_bias", h.bias, "head_bias")
    _check_logit_range(str(path), h.weight, h.bias, params.layers[4].bits)
    if head_bits is None:
        head_bits = max(2, int(np.abs(h.weight).max(initial=0)).bit_length() + 1)
    hs = head_scales or {}
    blob = _npz_bytes(arrays)
    man = {"format": FORMAT, "version": VERSION, "config": config_to_dict(cfg),
           "classes": classes,
           "class_names": [str(c) for c in class_names] if class_names is not None else None,
           "polarity": {"coding": polarity_coding, "code": [int(v) for v in params.pol_code]},
           "zero_point_mode": zero_point_mode,
           "layers": layers,
           "head": {"form": h.form, "in_dim": int(h.weight.shape[1]), "bits": int(head_bits),
                    "zp_in": int(params.layers[4].zp_out), "scale_in": hs.get("scale_in"),
                    "scale_w": hs.get("scale_w"), "logit_scale": hs.get("logit_scale")},
           "arrays": {k: {"dtype": str(v.dtype), "shape": list(v.shape)}
                      for k, v in arrays.items()},
           "arrays_sha256": hashlib.sha256(blob).hexdigest(),
           "meta": meta or {}}
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    atomic_write(path / ARRAYS, blob)          # arrays first: a manifest never points at nothing
    atomic_write(path / MANIFEST, (json.dumps(man, indent=2) + "\n").encode())
    return path


def _npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)            # uncompressed, deterministic member order
    return buf.getvalue()


def _check_logit_range(where: str, weight: np.ndarray, bias: np.ndarray, bits5: int) -> None:
    """Integer logits W·(z − zp) + b are int64 (golden model and PS head): the worst case over
    every grid code z in [0, 2^b5 − 1] must fit, or numpy would wrap silently."""
    w = [[int(v) for v in row] for row in np.asarray(weight)]     # Python ints: no overflow here
    top = (1 << bits5) - 1
    for c, (row, b) in enumerate(zip(w, (int(v) for v in np.asarray(bias)))):
        worst = sum(abs(v) for v in row) * top + abs(b)
        if worst > INT64_MAX:
            raise BundleError(f"{where}: head class {c}: logits could reach {worst}, beyond int64 "
                              f"(head_weight/head_bias too large)")


# ---------------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------------
def _need(d, key: str, want, where: str):
    """d[key] of JSON type `want` ("int", "str", "list", "dict"), or a BundleError naming it."""
    if not isinstance(d, dict) or key not in d:
        raise BundleError(f"{where}: missing field {key!r}")
    v = d[key]
    ok = {"int": _is_int(v), "str": isinstance(v, str), "list": isinstance(v, list),
          "dict": isinstance(v, dict)}[want]
    if not ok:
        raise BundleError(f"{where}.{key}: {v!r} is not {'an' if want == 'int' else 'a'} {want}")
    return v


def _int_list(d, key: str, n: int, where: str) -> tuple[int, ...]:
    v = _need(d, key, "list", where)
    if len(v) != n or not all(_is_int(x) for x in v):
        raise BundleError(f"{where}.{key}: {v!r} is not a list of {n} integers")
    return tuple(v)


def load_bundle(path) -> Bundle:
    path = Path(path)
    mf = path / MANIFEST
    if not path.is_dir():
        raise BundleError(f"{path}: not a bundle folder"
                          + ("" if path.exists() else " (no such file or directory)"))
    try:
        man = json.loads(mf.read_text())
    except FileNotFoundError:
        raise BundleError(f"{path}: no {MANIFEST} (not a bundle folder)") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BundleError(f"{mf}: not JSON ({exc})") from None
    if not isinstance(man, dict):
        raise BundleError(f"{mf}: must be a JSON object, got {type(man).__name__}")
    if man.get("format") != FORMAT:
        raise BundleError(f"{mf}: format {man.get('format')!r} is not {FORMAT!r}")
    if man.get("version") != VERSION:
        raise BundleError(f"{mf}: bundle version {man.get('version')!r} not supported "
                          f"(this reader knows {VERSION})")
    try:
        blob = (path / ARRAYS).read_bytes()
    except FileNotFoundError:
        raise BundleError(f"{path}: no {ARRAYS}") from None
    if hashlib.sha256(blob).hexdigest() != _need(man, "arrays_sha256", "str", str(mf)):
        raise BundleError(f"{path / ARRAYS}: does not match the manifest's SHA-256")
    try:
        arr = dict(np.load(io.BytesIO(blob), allow_pickle=False))
    except (ValueError, OSError, zipfile.BadZipFile) as exc:
        raise BundleError(f"{path / ARRAYS}: not a numpy .npz ({exc})") from None
    specs = _need(man, "arrays", "dict", str(mf))
    for k, d in specs.items():
        if not isinstance(d, dict) or k not in arr or list(arr[k].shape) != d.get("shape") \
                or str(arr[k].dtype) != d.get("dtype"):
            raise BundleError(f"{path / ARRAYS}: array {k} missing or not as the manifest "
                              f"says ({d!r})")
    for k, a in arr.items():
        kind = "conv_" + k.split("_", 1)[1] if k.startswith("conv") else k
        if kind in ARRAY_DTYPES and str(a.dtype) not in ARRAY_DTYPES[kind]:
            raise BundleError(f"{path / ARRAYS}: {k} is {a.dtype}; the format allows "
                              f"{' or '.join(ARRAY_DTYPES[kind])}")
    cfg = config_from_dict(_need(man, "config", "dict", str(mf)), f"{mf}: config")
    classes = _need(man, "classes", "int", str(mf))
    if classes < 1:
        raise BundleError(f"{mf}: classes must be >= 1, got {classes}")
    names = man.get("class_names")
    if names is not None and (not isinstance(names, list) or len(names) != classes
                              or not all(isinstance(n, str) for n in names)):
        raise BundleError(f"{mf}: class_names must be null or {classes} strings")
    pol = _need(man, "polarity", "dict", str(mf))
    pol_code = _int_list(pol, "code", 2, f"{mf}: polarity")
    mlayers = _need(man, "layers", "list", str(mf))
    if len(mlayers) != 5:
        raise BundleError(f"{mf}: layers must list 5 layers, got {len(mlayers)}")
    layers = []
    for i, L in enumerate(mlayers, start=1):
        w = f"{mf}: layers[{i - 1}] (conv{i})"
        ints = {k: _need(L, k, "int", w) for k in ("mult", "shift", "zp_in", "zp_out", "bits")}
        n = 4 if i == 1 else 2
        pos, dt = _int_list(L, "pos_code", n, w), _int_list(L, "dt_code", n, w)
        for k in (f"conv{i}_weight", f"conv{i}_bias"):
            if k not in arr:
                raise BundleError(f"{path / ARRAYS}: no array {k}")
        try:
            layers.append(LayerParams(arr[f"conv{i}_weight"].astype(np.int64),
                                      arr[f"conv{i}_bias"].astype(np.int64), ints["mult"],
                                      ints["shift"], ints["zp_out"], ints["bits"], pos, dt))
        except ValueError as exc:
            raise BundleError(f"{w}: {exc}") from None
        want_zp = 0 if i == 1 else mlayers[i - 2].get("zp_out")
        if ints["zp_in"] != want_zp:
            raise BundleError(f"{w}: zp_in {ints['zp_in']} differs from "
                              + ("0" if i == 1 else f"conv{i - 1} zp_out {want_zp}"))
    mhead = _need(man, "head", "dict", str(mf))
    form = mhead.get("form", "max4")
    for k in ("head_weight", "head_bias"):
        if k not in arr:
            raise BundleError(f"{path / ARRAYS}: no array {k}")
    try:
        head = HeadParams(arr["head_weight"].astype(np.int64), arr["head_bias"].astype(np.int64),
                          form)
    except ValueError as exc:
        raise BundleError(f"{mf}: head: {exc}") from None
    if head.weight.ndim != 2 or head.bias.shape != (head.weight.shape[0],):
        raise BundleError(f"{path / ARRAYS}: head_weight {head.weight.shape} and head_bias "
                          f"{head.bias.shape} do not fit together")
    _check_logit_range(str(path / ARRAYS), head.weight, head.bias, layers[4].bits)
    qp = QuantParams(layers, pol_code, head)
    try:
        qp.check(cfg)
    except ValueError as exc:
        raise BundleError(f"{path}: {exc}") from None
    if head.weight.shape[0] != classes:
        raise BundleError(f"{path}: head has {head.weight.shape[0]} classes, manifest says "
                          f"{classes}")
    return Bundle(man, qp, cfg)


# ---------------------------------------------------------------------------------------------
# Hardware
# ---------------------------------------------------------------------------------------------
def hw_config(bundle: Bundle, cfg: Config | None = None) -> tuple[Config, list[str]]:
    """The configuration to generate hardware for: the bundle's own, or `cfg` when its shapes
    and bits fit the bundle (m, II, FIFO, clock may differ). Returns (cfg, warnings)."""
    if cfg is None:
        return bundle.cfg, []
    b = bundle.cfg
    if cfg.dims != b.dims or cfg.bits != b.bits or cfg.in_features != b.in_features:
        raise BundleError(f"configuration {cfg.name} (dims {cfg.dims}, bits {cfg.bits}) does not "
                          f"fit the bundle (dims {b.dims}, bits {b.bits})")
    warn = [f"{f} = {getattr(cfg, f)} differs from the trained {getattr(b, f)}: the graph the "
            f"hardware builds is not the one the model was trained on"
            for f in ("beta", "time_window_us", "sensor_w", "sensor_h", "tick_bits")
            if getattr(cfg, f) != getattr(b, f)]
    return cfg, warn


def bundle_to_hw(path, outdir, cfg: Config | None = None) -> tuple[list[Path], list[str]]:
    """Hardware files (SV packages, weight .mem files) of a bundle via efgcn.hwgen.generate."""
    from efgcn import hwgen
    bundle = load_bundle(path)
    cfg, warn = hw_config(bundle, cfg)
    return hwgen.generate(cfg, outdir, bundle.params), warn
