"""The benchmark figures (`efgcn plot bench`), drawn from the committed results
(`efgcn.plots.results`, docs/results/*.json) and from efgcn.config:

* latency.png: latency from the last event to the last output beat per preset: ours with the
  paper schedule, -overlap and -skip-overlap on dense input (the worst case), -skip-overlap at
  the three event rates, -sparse-overlap on the bench's dense input (every vertex, not every
  neighbour offset) and at 1.35 M events/s, -proj-skip-overlap dense (the worst case of the
  projection schedules) and -proj-sparse-overlap at 1.35 M events/s, next to the paper's PL
  latency (Table 5) and the 0.5× / 0.35× / 0.1× targets.
* busy.png: sync-conv busy cycles per channel holding a vertex (a full sweep: the worst
  case the budget is for) vs the budget ΔT per layer and preset (load %):
  busy = 9·dim/m·SIZE² + 9 cycles from `Config.sweep_cycles` (the exact count the RTL tests
  assert and bench_top measured), ΔT = `Config.delta_t_cycles`; RTL-measured busy cycles from
  bench_top.json are marked where the file holds them.
* resources.png: yosys's estimate of efgcn_top (b-128-100ms, kept hierarchy: LUT, FF,
  BRAM36, DSP per instance) next to the paper's supplementary table, whole core in the titles.
"""
from __future__ import annotations

from pathlib import Path

from efgcn.config import SYNC_LAYERS, get_config
from efgcn.plots import pyplot
from efgcn.plots import results as R

PRESETS = ("s-128-100ms", "b-128-100ms", "l-128-100ms", "s-256-50ms", "b-256-50ms",
           "l-256-50ms")
# (label, source, schedule, case, colour): one bar per series and preset group
SERIES = (("ours, paper schedule", "top", "paper", "dense", "#4c72b0"),
          ("-overlap, dense", "lat", "overlap", "dense", "#55a868"),
          ("-skip-overlap, dense", "lat", "skip-overlap", "dense", "#8fd19e"),
          ("-skip-overlap, 1.35 M ev/s", "lat", "skip-overlap", "1.35", "#dd8452"),
          ("-skip-overlap, 0.3 M ev/s", "lat", "skip-overlap", "0.3", "#f0b27a"),
          ("-skip-overlap, 0.06 M ev/s", "lat", "skip-overlap", "0.06", "#fbe0c3"),
          ("-sparse-overlap, bench dense", "lat", "sparse-overlap", "dense", "#8172b3"),
          ("-sparse-overlap, 1.35 M ev/s", "lat", "sparse-overlap", "1.35", "#c44e52"),
          ("-proj-skip-overlap, dense (-proj's worst case)", "lat", "proj-skip-overlap", "dense",
           "#64b5cd"),
          ("-proj-sparse-overlap, 1.35 M ev/s", "lat", "proj-sparse-overlap", "1.35", "#1f5f7a"))


_LABEL_BOX = dict(facecolor="white", edgecolor="none", pad=0.8)


def _ms(v: float) -> str:
    """A latency as the README writes it: 2 decimals, 3 below 0.1 ms."""
    return f"{v:.2f}" if v >= 0.1 else f"{v:.3f}"


def _ratio(r: float) -> str:
    return f"{r:.2f}" if r >= 0.095 else f"{r:.3f}"


def _short(config: str) -> str:
    """s-128-100ms -> S-128."""
    v, beta = config.split("-")[:2]
    return f"{v.upper()}-{beta}"


def latency_groups(top: dict, lat: dict, paper: dict) -> list[tuple[str, list[float | None],
                                                                    float | tuple]]:
    """[(label, ms per SERIES (None: not measured), paper ms)] per preset; presets whose
    figures are all equal (the three 256 ones) share one group, labelled S/B/L-256."""
    t = {r["config"]: r.get("latency_ms") for r in top["results"] if r.get("sim") == "verilator"}
    la = {(r["config"], r["schedule"], r["case"]): r["latency_ms"] for r in lat["results"]}
    groups: list[tuple[list[str], list, object]] = []
    for c in PRESETS:
        vals = [t.get(c) if src == "top" else la.get((c, sch, case))
                for _, src, sch, case, _ in SERIES]
        if all(v is None for v in vals):
            continue
        p = paper.get(c)
        last = groups[-1] if groups else None
        if last and last[1] == vals and last[2] == p and last[0][0].split("-")[1:] == \
                c.split("-")[1:]:
            last[0].append(c)
        else:
            groups.append(([c], vals, p))
    out = []
    for cs, vals, p in groups:
        beta = cs[0].split("-")[1]
        label = "/".join(x.split("-")[0].upper() for x in cs) + f"-{beta}"
        out.append((label, vals, p))
    return out


def plot_latency(top: dict, lat: dict, paper: dict, out, dpi: int = 130) -> Path:
    plt = pyplot("efgcn plot bench")
    groups = latency_groups(top, lat, paper)
    if not groups:
        raise R.ResultsError("no latency figures of the presets in the results files")
    n = len(SERIES) + 1
    width = 0.8 / n
    fig, ax = plt.subplots(figsize=(13.5, 5.8), layout="constrained")
    for g, (label, vals, p) in enumerate(groups):
        lo, hi = (p if isinstance(p, tuple) else (p, p)) if p is not None else (None, None)
        x0 = g - 0.4 + width / 2
        if p is not None:
            mid = (lo + hi) / 2
            ax.bar(x0, mid, width, color="0.55", edgecolor="black", lw=0.5,
                   label="paper, PL (Table 5)" if g == 0 else None)
            ax.text(x0, mid * 1.06, _ms(lo) if lo == hi else f"{_ms(lo)}–{_ms(hi)}",
                    ha="center", va="bottom", fontsize=7, rotation=90, bbox=_LABEL_BOX,
                    zorder=5)
            for f, ls, name in ((0.5, "--", "0.5× paper (worst-case target, round 1)"),
                                (0.35, "-.", "0.35× paper (worst-case target, round 2)"),
                                (0.1, ":", "0.1× paper (realistic-stream target)")):
                ax.hlines(f * lo, g - 0.45, g + 0.45, colors="black", linestyles=ls, lw=1,
                          label=name if g == 0 else None)
        for s, ((name, *_, colour), v) in enumerate(zip(SERIES, vals)):
            x = x0 + (s + 1) * width
            if v is None:
                ax.text(x, 0.06, "not run", ha="center", va="bottom", fontsize=6, rotation=90)
                continue
            ax.bar(x, v, width, color=colour, edgecolor="black", lw=0.5,
                   label=name if g == 0 else None)
            ratio = f" ({_ratio(v / lo)}×)" if p is not None else ""
            ax.text(x, v * 1.06, f"{_ms(v)}{ratio}", ha="center", va="bottom", fontsize=7,
                    rotation=90, bbox=_LABEL_BOX, zorder=5)
    ax.set_yscale("log")
    ax.set_ylim(0.05, 90)   # room above the bars for the legend
    ax.set_xticks(range(len(groups)), [g[0] for g in groups])
    ax.set_xlabel("preset")
    ax.set_ylabel("latency, last event → last output beat [ms] (log scale)")
    ax.set_title("efgcn_top latency per preset (RTL simulation, Verilator, 200 MHz) vs the "
                 "paper's PL latency\n(ratios to the paper in brackets; dense = every vertex "
                 "of every layer present, the worst case; rates = synthetic-dataset streams)",
                 fontsize=10)
    ax.legend(ncol=3, fontsize=8, loc="upper left", framealpha=0.9)
    ax.grid(axis="y", which="both", alpha=0.25)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return Path(out)


def busy_rows(configs=PRESETS, measured: dict | None = None) -> list[dict]:
    """Per preset and sync conv: m, busy cycles per channel (9·dim/m·SIZE² + 9), ΔT cycles,
    load, and the RTL-measured busy cycles of bench_top.json's rows where present."""
    meas = {r["config"]: r.get("busy_last_channel") or {}
            for r in (measured or {}).get("results", [])}
    rows = []
    for c in configs:
        cfg = get_config(c)
        for layer in SYNC_LAYERS:
            busy = cfg.sweep_cycles(layer) + 9
            budget = cfg.delta_t_cycles(layer)
            rows.append({"config": c, "layer": f"conv{layer}", "m": cfg.m(layer), "busy": busy,
                         "budget": budget, "load": busy / budget,
                         "measured": meas.get(c, {}).get(f"conv{layer}")})
    return rows


def plot_busy(top: dict | None, out, configs=PRESETS, dpi: int = 130) -> Path:
    plt = pyplot("efgcn plot bench")
    rows = busy_rows(configs, top)
    colours = ("#4c72b0", "#55a868", "#c44e52", "#8172b2")
    fig, ax = plt.subplots(figsize=(11, 5.2), layout="constrained")
    width = 0.8 / len(SYNC_LAYERS)
    any_measured = False
    for g, c in enumerate(configs):
        for i, r in enumerate(x for x in rows if x["config"] == c):
            x = g - 0.4 + width * (i + 0.5)
            ax.bar(x, 100 * r["load"], width, color=colours[i], edgecolor="black", lw=0.5,
                   label=r["layer"] if g == 0 else None)
            text = f"{r['busy']:,} cyc, {100 * r['load']:.1f} %, m = {r['m']}"
            if r["load"] > 0.45:                  # inside a tall bar, else above it
                ax.text(x, 100 * r["load"] - 2, text, ha="center", va="top", rotation=90,
                        fontsize=7, color="white")
            else:
                ax.text(x, 100 * r["load"] + 1.5, text, ha="center", va="bottom",
                        rotation=90, fontsize=7)
            if r["measured"] is not None:
                ax.plot(x, 100 * r["measured"] / r["budget"], "k_", ms=12, mew=2,
                        label="measured in RTL simulation" if not any_measured else None)
                any_measured = True
    ax.axhline(100, color="#c44e52", lw=1.2, ls="--", label="budget ΔT (channel period)")
    ax.set_ylim(0, 125)
    budgets = {c: sorted({r["budget"] for r in rows if r["config"] == c}) for c in configs}
    ax.set_xticks(range(len(configs)), [
        f"{_short(c)} ({c})\nΔT " + " / ".join(f"{b:,}" for b in budgets[c]) + " cyc"
        for c in configs], fontsize=8)
    ax.set_xlabel("preset")
    ax.set_ylabel("busy cycles per channel / ΔT cycles [%]")
    ax.set_title("Synchronous convolutions conv2–conv5: busy cycles per channel holding a vertex "
                 "(a full sweep) vs the channel budget ΔT (200 MHz)\nbusy = 9·dim/m·SIZE² + 9 "
                 "cycles computed from efgcn.config (the exact count test_u_sync_conv asserts "
                 "and bench_top measured);\nΔT = the channel period in cycles (conv2/3, "
                 "conv4/5), m = multipliers per layer by the budget rule", fontsize=10)
    ax.legend(ncol=3, fontsize=8, loc="upper left", framealpha=0.9)
    ax.grid(axis="y", alpha=0.25)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return Path(out)


RESOURCE_TITLES = {"lut": "LUT", "ff": "FF", "bram36": "BRAM36", "dsp": "DSP"}


def _count(v: float) -> str:
    """A resource count as the README writes it: 35,333; 13.5."""
    return f"{v:,.0f}" if float(v).is_integer() else f"{v:,.1f}"


def plot_resources(est: dict, out, dpi: int = 130) -> Path:
    plt = pyplot("efgcn plot bench")
    rows = list(est["paper"])
    fig, axes = plt.subplots(1, len(R.RESOURCE_KINDS), figsize=(15, 6.2), sharey=True,
                             layout="constrained")
    y = range(len(rows))
    h = 0.38
    for ax, k in zip(axes, R.RESOURCE_KINDS):
        ours = [est["ours"][r][k] or 0 for r in rows]
        paper = [est["paper"][r][k] or 0 for r in rows]
        ax.barh([i - h / 2 for i in y], ours, h, color="#4c72b0", label="ours (yosys)")
        ax.barh([i + h / 2 for i in y], paper, h, color="0.65", label="paper (Vivado)")
        top = max(ours + paper) or 1
        for i, (a, b) in enumerate(zip(ours, paper)):
            ax.text(a + top * 0.01, i - h / 2, _count(a), va="center", fontsize=6.5)
            ax.text(b + top * 0.01, i + h / 2, _count(b), va="center", fontsize=6.5,
                    color="0.35")
        ax.set_xlim(0, top * 1.22)
        t_ours, t_paper = est["total"]["ours"][k], est["total"]["paper"][k]
        ax.set_title(f"{RESOURCE_TITLES[k]}\nwhole core: ours {_count(t_ours)}, "
                     f"paper {_count(t_paper)}", fontsize=9)
        ax.grid(axis="x", alpha=0.25)
    axes[0].set_yticks(list(y), [r.removeprefix("u_") for r in rows], fontsize=8)
    axes[0].invert_yaxis()
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"Resources per instance, {est['config']}: yosys synth_xilinx -family xcup "
                 "(random parameters, kept hierarchy) vs the paper's supplementary table "
                 "(Vivado, ZCU104)\nyosys is not Vivado: it maps multipliers, carries and "
                 "memory modes differently; compare orders of magnitude", fontsize=10)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return Path(out)


def plot_all(results_dir=R.RESULTS_DIR, out_dir="docs/img") -> list[Path]:
    """latency.png, busy.png and resources.png in out_dir from the results files in
    results_dir."""
    results_dir, out_dir = Path(results_dir), Path(out_dir)
    top = R.load(results_dir / R.TOP, "bench_top")
    lat = R.load(results_dir / R.LATENCY, "bench_latency")
    paper = R.paper_latency_ms(results_dir / R.PAPER)
    est = R.estimate(results_dir / R.RESOURCES)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [plot_latency(top, lat, paper, out_dir / "latency.png"),
            plot_busy(top, out_dir / "busy.png"),
            plot_resources(est, out_dir / "resources.png")]


