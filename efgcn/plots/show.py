"""`efgcn show`: pictures of an event stream as the core sees it.

* `render_window`: one TIME_WINDOW of a recording as a PNG: the event frame by polarity, the
  recording's event rate with the window marked, a space-time panel (t against x) of the event
  graph, and the event graph, pool1 graph and pool2 graph (built with the golden rules by
  `efgcn.model.graphs.build_graphs`) coloured by time.
* `animate`: a sliding window of one TIME_WINDOW moved in steps of TW/4 (one output period) as a
  GIF (Pillow) or MP4 (ffmpeg): the events, the event graph and, given a bundle, the head's
  prediction of every period from the golden model running it (`efgcn.golden.pipeline.run`).

Time is "stream time" (`recording`): file time, with a file's segments (runs between RESETs,
e.g. the samples of a sample-mode file) laid end to end on the TW/4 grid. Large graphs are
drawn thin and transparent, subsampled evenly to a stated number of edges ("N of M edges
drawn"), so the structure stays visible at realistic event counts.
Torch-free; needs matplotlib (`efgcn.plots.pyplot`).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from efgcn import events as E
from efgcn.config import Config
from efgcn.plots import pyplot

ON_COLOUR, OFF_COLOUR, BOTH_COLOUR = "#d62728", "#1f77b4", "#8e44ad"
TIME_CMAP = "viridis"
EDGE_COLOUR = "0.15"


class ShowError(ValueError):
    """A window, frame count or output that cannot be drawn."""


@dataclasses.dataclass
class Window:
    events: np.ndarray          # EVENT records inside the sensor, t rebased: 0 <= t < TW
    t0_us: int                  # start of the window in stream time
    index: int | None           # K when chosen as window K
    n_windows: int              # windows of the stream (window_starts)


@dataclasses.dataclass
class Recording:
    """The EVENT records inside the sensor on one time axis, "stream time": the segments
    (runs between RESETs, each its own timeline on the core) laid end to end, each shifted by
    a multiple of TW/4 so the core's output periods stay on the TW/4 grid. Without RESETs
    stream time is file time."""
    events: np.ndarray                  # t = stream time (us), sorted
    offsets: list[int]                  # per segment: stream time = segment time + offset
    spans: list[tuple[int, int]]        # per segment: stream-time [start, end)
    outside: int                        # events outside the sensor (not drawn)


def recording(ev: np.ndarray, cfg: Config) -> Recording:
    ev = E.as_events(ev)
    step = cfg.time_window_us // 4
    kind = ev["kind"]
    seg = np.cumsum(kind == E.KIND_RESET)          # non-decreasing: segments are runs
    is_ev = kind == E.KIND_EVENT
    inside = is_ev & (ev["x"] < cfg.sensor_w) & (ev["y"] < cfg.sensor_h)
    timed = is_ev | (kind == E.KIND_ADVANCE)
    parts, offsets, spans, end_prev = [], [], [], 0
    for sg in np.unique(seg[timed]):
        lo, hi = np.searchsorted(seg, [sg, sg + 1])
        t = ev["t"][lo:hi].astype(np.int64)
        tm, ins = timed[lo:hi], inside[lo:hi]
        first = int(t[tm].min()) // step * step
        evs = is_ev[lo:hi]
        end = max(([int(t[evs].max()) + 1] if evs.any() else []) + [int(t[tm].max())])
        off = 0 if not offsets else -(-end_prev // step) * step - first
        part = ev[lo:hi][ins]
        order = np.argsort(t[ins], kind="stable")
        part = part[order]
        part["t"] = (t[ins][order] + off).astype(np.uint64)
        parts.append(part)
        offsets.append(off)
        spans.append((first + off, end + off))
        end_prev = end + off
    events = np.concatenate(parts) if parts else np.zeros(0, E.EVENT_DTYPE)
    return Recording(events, offsets, spans, int((is_ev & ~inside).sum()))


def window_starts(rec: Recording, cfg: Config) -> list[tuple[int, int]]:
    """(start, segment end) of every window, in order: per segment from its first event in
    steps of TW while events remain (as a model's training window starts at its first
    event; a sample-mode file's window K is its sample K)."""
    t = rec.events["t"].astype(np.int64)
    tw = cfg.time_window_us
    out = []
    for a, b in rec.spans:
        i, j = np.searchsorted(t, [a, b])
        if i < j:
            out += [(int(t[i]) + k * tw, b) for k in range((int(t[j - 1]) - int(t[i])) // tw + 1)]
    return out


def select_window(rec: Recording, cfg: Config, window: int | None = None,
                  t0_us: int | None = None) -> Window:
    """Window K (`window_starts`; default 0) or the window starting at `t0_us` (stream time),
    cut at its segment's end."""
    if window is not None and t0_us is not None:
        raise ShowError("give a window number or a start time (--window or --t0), not both")
    ev = rec.events
    if not len(ev):
        raise ShowError("no events inside the sensor")
    tw = cfg.time_window_us
    t = ev["t"].astype(np.int64)
    starts = window_starts(rec, cfg)
    n = len(starts)
    if t0_us is None:
        k = 0 if window is None else int(window)
        if not 0 <= k < n:
            raise ShowError(f"window {k} does not exist: the stream holds windows 0..{n - 1} "
                            f"of {tw} us")
        t0, seg_end = starts[k]
    else:
        k, t0 = None, int(t0_us)
        first, last = int(t[0]), int(t[-1])
        if not first - tw < t0 <= last:
            raise ShowError(f"t0 {t0} us: no events in [t0, t0 + {tw} us) (the stream runs "
                            f"from {first} to {last} us)")
        seg_end = next((b for a, b in rec.spans if t0 < b), t0 + tw)
    lo, hi = np.searchsorted(t, [t0, min(t0 + tw, seg_end)])
    out = ev[lo:hi].copy()
    out["t"] = (t[lo:hi] - t0).astype(np.uint64)
    return Window(out, t0, k, n)


def _even(n: int, k: int) -> np.ndarray:
    """Indices of k evenly spaced items out of n (all when n <= k): deterministic subsampling."""
    if n <= k:
        return np.arange(n)
    return np.linspace(0, n - 1, k).astype(np.int64)


def _edges_text(drawn: int, total: int) -> str:
    return f"{total:,} edges" if drawn == total else f"{drawn:,} of {total:,} edges drawn"


def _polarity_image(ev: np.ndarray, w: int, h: int) -> np.ndarray:
    """RGBA image: white, ON-only pixels red, OFF-only blue, pixels with both purple."""
    from matplotlib.colors import to_rgba
    idx = ev["y"].astype(np.int64) * w + ev["x"].astype(np.int64)
    on = np.bincount(idx[ev["p"] == 1], minlength=w * h) > 0
    off = np.bincount(idx[ev["p"] == 0], minlength=w * h) > 0
    img = np.ones((w * h, 4))
    img[on & ~off] = to_rgba(ON_COLOUR)
    img[off & ~on] = to_rgba(OFF_COLOUR)
    img[on & off] = to_rgba(BOTH_COLOUR)
    return img.reshape(h, w, 4)


def draw_events(ax, ev: np.ndarray, cfg: Config, title: str) -> None:
    from matplotlib.patches import Patch
    ax.imshow(_polarity_image(ev, cfg.sensor_w, cfg.sensor_h), interpolation="nearest",
              extent=(-0.5, cfg.sensor_w - 0.5, cfg.sensor_h - 0.5, -0.5))
    n_on = int((ev["p"] == 1).sum())
    ax.legend(handles=[Patch(color=ON_COLOUR, label=f"ON ({n_on:,} events)"),
                       Patch(color=OFF_COLOUR, label=f"OFF ({len(ev) - n_on:,} events)"),
                       Patch(color=BOTH_COLOUR, label="pixel with both polarities")],
              loc="upper right", fontsize=7, framealpha=0.85)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("x [pixels]")
    ax.set_ylabel("y [pixels]")


def _marker_size(cells: int) -> float:
    """Scatter size (points²) of a vertex: about half a grid cell on a ~4-inch panel."""
    return max(2.0, (150.0 / cells) ** 2)


def draw_graph_xy(ax, xy: np.ndarray, src: np.ndarray, dst: np.ndarray, t_ms: np.ndarray,
                  norm, cells: int, max_edges: int, what: str, unit: str,
                  size: float | None = None) -> dict:
    """Vertices at `xy` coloured by time (`norm`, TIME_CMAP), edges src -> dst thin and
    transparent under them, at most `max_edges`; the axes span the graph's `cells` x `cells`."""
    from matplotlib.collections import LineCollection
    sel = _even(len(src), max_edges)
    seg = np.stack([xy[src[sel]], xy[dst[sel]]], 1).astype(np.float64)
    alpha = float(np.clip(600.0 / max(1, len(sel)), 0.08, 0.3))
    ax.add_collection(LineCollection(seg, colors=EDGE_COLOUR, linewidths=0.4, alpha=alpha,
                                     zorder=1, rasterized=True))
    order = np.argsort(t_ms, kind="stable")                  # the latest vertices on top
    ax.scatter(xy[order, 0], xy[order, 1], c=t_ms[order], cmap=TIME_CMAP, norm=norm,
               s=size or _marker_size(cells), linewidths=0, zorder=2, rasterized=True)
    ax.set_xlim(-0.5, cells - 0.5)
    ax.set_ylim(cells - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"y [{unit}]")
    ax.set_title(f"{what}: {len(xy):,} vertices, {_edges_text(len(sel), len(src))}",
                 fontsize=10)
    return {"drawn": int(len(sel)), "total": int(len(src))}


def ribbon_xy(pos: np.ndarray, n_chan: int) -> np.ndarray:
    """Pooled vertices (x, y, channel) placed inside their cell by channel, early at the
    left and late at the right, so the channels of one cell do not hide each other."""
    off = ((pos[:, 2] + 0.5) / n_chan - 0.5) * 0.8
    return np.stack([pos[:, 0] + off, pos[:, 1]], 1).astype(np.float64)


def draw_space_time(ax, xn: np.ndarray, t_ms: np.ndarray, pol: np.ndarray, src: np.ndarray,
                    dst: np.ndarray, cfg: Config, max_edges: int) -> None:
    """The event graph seen from the side: t across, x (graph cells) up, polarity colours."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D
    sel = _even(len(src), max_edges)
    pts = np.stack([t_ms, xn], 1)
    alpha = float(np.clip(600.0 / max(1, len(sel)), 0.06, 0.5))
    ax.add_collection(LineCollection(np.stack([pts[src[sel]], pts[dst[sel]]], 1), linewidths=0.4,
                                     colors=EDGE_COLOUR, alpha=alpha, rasterized=True))
    s = 4.0 if len(t_ms) < 5000 else 1.0
    ax.scatter(t_ms[pol == 1], xn[pol == 1], s=s, c=ON_COLOUR, linewidths=0, rasterized=True)
    ax.scatter(t_ms[pol == 0], xn[pol == 0], s=s, c=OFF_COLOUR, linewidths=0, rasterized=True)
    ax.set_xlim(0, cfg.time_window_us / 1000)
    ax.set_ylim(-0.5, cfg.beta - 0.5)
    ax.set_xlabel("t in window [ms]")
    ax.set_ylabel("x [graph cells]")
    ax.legend(handles=[Line2D([], [], ls="", marker="o", color=ON_COLOUR, label="ON event"),
                       Line2D([], [], ls="", marker="o", color=OFF_COLOUR, label="OFF event"),
                       Line2D([], [], color=EDGE_COLOUR, label="edge")],
              loc="upper right", fontsize=7, framealpha=0.85)
    ax.set_title(f"event graph, t against x: {_edges_text(len(sel), len(src))}\n(an edge "
                 f"reaches <= 3 ticks = {3 * float(cfg.tick_us) / 1000:.2g} ms back)",
                 fontsize=10)


def draw_timeline(ax, rec: Recording, spans: list[tuple[int, int, str]], bins: int = 200,
                  labels: list[tuple[float, str]] = (),
                  span: tuple[int, int] | None = None) -> None:
    """Event rate (ON and OFF, events/ms) against stream time over `span` (default: the whole
    stream), the drawn window(s) shaded, segment starts (RESET) dotted; `labels` (time ms,
    text) are written in a band above the curve."""
    ev = rec.events
    t = ev["t"].astype(np.int64)
    lo, hi = span or (int(t[0]), int(t[-1]) + 1)
    for a, b, _ in spans:
        lo, hi = min(lo, a), max(hi, b)
    edges = np.linspace(lo, hi, bins + 1)
    width_ms = (edges[1] - edges[0]) / 1000
    top = 1.0
    for p, colour, name in ((1, ON_COLOUR, "ON"), (0, OFF_COLOUR, "OFF")):
        h, _ = np.histogram(t[ev["p"] == p], edges)
        ax.plot(edges[:-1] / 1000 + width_ms / 2, h / width_ms, color=colour, lw=1, label=name)
        top = max(top, float(h.max()) / width_ms)
    for a, b, name in spans:
        ax.axvspan(a / 1000, b / 1000, color="0.5", alpha=0.2, lw=0, label=name)
    starts = [a for a, _ in rec.spans[1:] if lo < a < hi]
    for i, a in enumerate(starts):
        ax.axvline(a / 1000, color="black", ls=":", lw=1,
                   label="segment start (after RESET)" if i == 0 else None)
    ax.set_ylim(0, top * (1.35 if labels else 1.08))
    for x, text in labels:
        ax.text(x, top * 1.2, text, ha="center", va="center", fontsize=7)
    ax.set_xlim(lo / 1000, hi / 1000)
    ax.set_xlabel("t [ms] (file time)" if len(rec.spans) < 2 else
                  f"t [ms] (stream time: the file's {len(rec.spans)} segments end to end)")
    ax.set_ylabel("events / ms")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)


def _graphs(cfg: Config, win: np.ndarray):
    from efgcn.model.graphs import build_graphs            # numpy only (no torch)
    return build_graphs(cfg, [win], keep_events=True)


def _pool_time_ms(cfg: Config, chan: np.ndarray, level: int) -> np.ndarray:
    """Centre of pool<level> channel `chan` in window time (ms): 4 (pool1) or 8 (pool2) ticks."""
    ticks = 4 * level
    return (chan.astype(np.float64) + 0.5) * ticks * float(cfg.tick_us) / 1000


def render_window(ev: np.ndarray, cfg: Config, out, *, window: int | None = None,
                  t0_us: int | None = None, title: str = "", max_edges: int = 20_000,
                  figsize=(17.0, 10.0), dpi: int = 100) -> dict:
    """One window of `ev` (window K or the one starting at t0_us, default the first) with
    configuration `cfg` as the PNG `out` (figsize·dpi pixels). Returns the counts drawn."""
    plt = pyplot("efgcn show")
    from matplotlib.colors import Normalize
    rec = recording(ev, cfg)
    win = select_window(rec, cfg, window, t0_us)
    gs = _graphs(cfg, win.events)
    tw_ms = cfg.time_window_us / 1000
    norm = Normalize(0, tw_ms)
    t_ms = win.events["t"].astype(np.float64) / 1000
    src0, dst0 = gs.src0.astype(np.int64), gs.dst0.astype(np.int64)
    keep = src0 != dst0                                       # self loops are not drawn
    src0, dst0 = src0[keep], dst0[keep]
    pos0 = gs.pos0.astype(np.float64)

    fig, ax = plt.subplots(2, 3, figsize=figsize, layout="constrained")
    where = (f"window {win.index} of {win.n_windows}" if win.index is not None
             else f"window from t0 = {win.t0_us} us")
    draw_events(ax[0, 0], win.events, cfg, f"events in the window ({len(win.events):,})")
    draw_timeline(ax[0, 1], rec, [(win.t0_us, win.t0_us + cfg.time_window_us,
                                   f"drawn: {where}")])
    ax[0, 1].set_title(f"the stream: {len(rec.events):,} events, {win.n_windows} window(s) of "
                       f"{tw_ms:g} ms", fontsize=10)
    draw_space_time(ax[0, 2], pos0[:, 0], t_ms, gs.pol, src0, dst0, cfg, max_edges)
    info = {"events": len(win.events), "outside_sensor": rec.outside, "t0_us": win.t0_us,
            "window": win.index, "n_windows": win.n_windows}
    e = draw_graph_xy(ax[1, 0], pos0[:, :2], src0, dst0, t_ms, norm, cfg.beta, max_edges,
                      "event graph", f"graph cells, β = {cfg.beta}")
    info.update(event_edges=e["total"], event_edges_drawn=e["drawn"])
    for level, a in ((1, ax[1, 1]), (2, ax[1, 2])):
        pos = gs.arrays[f"pos{level}"].astype(np.float64)
        src = gs.arrays[f"src{level}"].astype(np.int64)
        dst = gs.arrays[f"dst{level}"].astype(np.int64)
        f = 4 if level == 1 else 8
        cells, n_chan = cfg.beta // f, cfg.beta // f
        e = draw_graph_xy(a, ribbon_xy(pos, n_chan), src, dst,
                          _pool_time_ms(cfg, pos[:, 2], level), norm, cells, max_edges,
                          f"pool{level} graph", f"pool{level} cells = {f}×{f} graph cells",
                          size=(150.0 / cells) ** 2 / 2)
        a.set_title(a.get_title() + f"\n{n_chan} channels of {f * float(cfg.tick_us) / 1000:.3g} "
                    f"ms, drawn early → late inside each cell", fontsize=10)
        info.update({f"pool{level}_vertices": len(pos), f"pool{level}_edges": e["total"]})
    sm = plt.cm.ScalarMappable(norm=norm, cmap=TIME_CMAP)
    fig.colorbar(sm, ax=ax[1, :], location="right", shrink=0.9, pad=0.01,
                 label="t in window [ms] (pooled vertices: centre of their channel)")
    fig.suptitle(title or f"{cfg.name}: β {cfg.beta}, TIME_WINDOW {tw_ms:g} ms, {where}",
                 fontsize=12)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return info


# ---------------------------------------------------------------------------------------------
# Animation
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class Model:
    """What the animation needs of a bundle: the golden parameters and the class names."""
    params: object              # efgcn.golden.quant.QuantParams
    class_names: list[str]


def frame_ends(rec: Recording, cfg: Config, frames: int, t0_us: int | None = None) -> list[int]:
    """End times (file µs) of the animation's sliding windows: one per output period (TW/4,
    aligned to multiples of TW/4 as the core's periods are), from the period holding the first
    event (or t0_us) while periods still hold events, at most `frames`."""
    if frames < 1:
        raise ShowError(f"frames must be >= 1, got {frames}")
    if not len(rec.events):
        raise ShowError("no events inside the sensor")
    step = cfg.time_window_us // 4
    t = rec.events["t"].astype(np.int64)
    start = int(t[0]) if t0_us is None else int(t0_us)
    if start > int(t[-1]):
        raise ShowError(f"t0 {start} us is after the last event ({int(t[-1])} us)")
    first = (start // step + 1) * step
    last = (int(t[-1]) // step + 1) * step
    return list(range(first, min(last, first + (frames - 1) * step) + 1, step))


def predictions(rec: Recording, cfg: Config, model: Model, start: int, end: int) -> dict:
    """{stream output period K: golden Prediction} for the events start <= t < end (stream
    time). Each segment runs on its own (the core resets between them) with an ADVANCE that
    closes its last period (not the period after its end that a RESET flushes: the next
    segment is drawn there); its period k is stream period k + offset / (TW/4). Stream period
    K ends at (K + 1)·TW/4."""
    from efgcn.golden import pipeline
    step = cfg.time_window_us // 4
    t = rec.events["t"].astype(np.int64)
    out = {}
    for off, (a, b) in zip(rec.offsets, rec.spans):
        lo, hi = max(a, start), min(b, end)
        if lo >= hi:
            continue
        i, j = np.searchsorted(t, [lo, hi])
        part = rec.events[i:j].copy()
        part["t"] = (t[i:j] - off).astype(np.uint64)            # back to segment time
        close = min(end, -(-b // step) * step) - off
        run = pipeline.run(cfg, model.params, events=E.concat(part, E.advance(close)))
        out.update({p.period + off // step: p for p in run.predictions})
    return out


def animate(ev: np.ndarray, cfg: Config, out, *, frames: int = 20, t0_us: int | None = None,
            model: Model | None = None, max_edges: int = 4000, max_points: int = 30_000,
            fps: float = 3.0, dpi: int = 90, still=None, title: str = "",
            progress=None) -> dict:
    """Write an animation (.gif with Pillow, .mp4 with ffmpeg) of a sliding TIME_WINDOW moved
    by TW/4 per frame: events, event graph, and the bundle's predictions with `model`. At most
    `max_edges` edges and `max_points` vertices are drawn per frame (time per frame bounded).
    `still`: also write the last frame as this PNG. `progress`: called once per frame written
    (e.g. a tqdm bar's update). Returns frame count and periods."""
    plt = pyplot("efgcn show --animate")
    from matplotlib import animation
    from matplotlib.colors import Normalize
    out = Path(out)
    ext = out.suffix.lower()
    if ext == ".gif":
        writer = animation.PillowWriter(fps=fps)
    elif ext == ".mp4":
        if not animation.FFMpegWriter.isAvailable():
            raise ShowError(f"{out}: writing .mp4 needs ffmpeg on PATH (not found); "
                            f"write a .gif instead")
        writer = animation.FFMpegWriter(fps=fps)
    else:
        raise ShowError(f"{out}: unknown animation type {ext!r} (expected .gif or .mp4)")
    rec = recording(ev, cfg)
    ends = frame_ends(rec, cfg, frames, t0_us)
    tw, step = cfg.time_window_us, cfg.time_window_us // 4
    t_all = rec.events["t"].astype(np.int64)
    start = max(int(t_all[0]), ends[0] - tw) if t0_us is None else max(int(t0_us), ends[0] - tw)
    preds = predictions(rec, cfg, model, start, ends[-1]) if model is not None else {}
    norm = Normalize(-tw / 1000, 0)

    fig = plt.figure(figsize=(14, 6.6) if model else (10, 6.6), layout="constrained")
    grid = fig.add_gridspec(2, 3 if model else 2, height_ratios=(3, 1.1))
    ax_ev, ax_g = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    ax_p = fig.add_subplot(grid[0, 2]) if model else None
    ax_t = fig.add_subplot(grid[1, :])
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=TIME_CMAP), ax=ax_g, shrink=0.8,
                 label="t − frame time [ms]")
    period_of = {e: e // step - 1 for e in ends}
    shown = []
    with writer.saving(fig, str(out), dpi):
        for j, end in enumerate(ends):
            a = max(start, end - tw)
            lo, hi = np.searchsorted(t_all, [a, end])
            win = rec.events[lo:hi].copy()
            win["t"] = (t_all[lo:hi] - (end - tw)).astype(np.uint64)   # 0 <= t < TW
            for axis in (ax_ev, ax_g, ax_t) + ((ax_p,) if ax_p else ()):
                axis.cla()
            draw_events(ax_ev, win, cfg, f"events in the window ({len(win):,})")
            if len(win):
                gs = _graphs(cfg, win)
                src, dst = gs.src0.astype(np.int64), gs.dst0.astype(np.int64)
                keep = src != dst
                vsel = _even(len(win), max_points)
                remap = np.full(len(win), -1, np.int64)
                remap[vsel] = np.arange(len(vsel))
                src, dst = remap[src[keep]], remap[dst[keep]]
                both = (src >= 0) & (dst >= 0)
                n_edges = int(keep.sum())
                e = draw_graph_xy(ax_g, gs.pos0[vsel, :2].astype(np.float64), src[both],
                                  dst[both], win["t"][vsel].astype(np.float64) / 1000 - tw / 1000,
                                  norm, cfg.beta, max_edges, "event graph",
                                  f"graph cells, β = {cfg.beta}")
                drawn = f"{len(vsel):,} of {len(win):,} vertices drawn" if len(vsel) < len(win) \
                    else f"{len(win):,} vertices"
                ax_g.set_title(f"event graph: {drawn},\n{_edges_text(e['drawn'], n_edges)}",
                               fontsize=10)
            else:
                ax_g.set_title("event graph: no events")
                ax_g.set_xlim(-0.5, cfg.beta - 0.5)
                ax_g.set_ylim(cfg.beta - 0.5, -0.5)
                ax_g.set_aspect("equal")
            k = period_of[end]
            labels = []
            if model:
                labels = [((e_ + 0.0) / 1000 - step / 2000,
                           model.class_names[preds[period_of[e_]].label])
                          for e_ in ends[: j + 1] if period_of[e_] in preds]
                _draw_prediction(ax_p, preds.get(k), model.class_names, k)
            draw_timeline(ax_t, rec, [(a, end, "sliding window")], labels=labels,
                          span=(start, ends[-1]))
            ax_t.set_title("event rate; grey: the window drawn" + (
                "; text: the class predicted after each output period (TW/4)" if model else ""),
                fontsize=9)
            fig.suptitle(title or f"{cfg.name}: window [{a / 1000:.1f}, {end / 1000:.1f}) "
                         f"ms, frame {j + 1}/{len(ends)}, output period k = {k}", fontsize=12)
            writer.grab_frame()
            if progress is not None:
                progress()
            if j == 0:
                fig.set_layout_engine("none")      # keep the axes still from frame to frame
            shown.append(k)
        if still is not None:
            fig.savefig(still, dpi=dpi)
    plt.close(fig)
    return {"frames": len(ends), "periods": shown,
            "predictions": {k: preds[k].label for k in shown if k in preds}}


def _draw_prediction(ax, pred, names: list[str], k: int) -> None:
    """Head logits (integers) of period k, the predicted class highlighted."""
    y = np.arange(len(names))
    if pred is None:
        ax.barh(y, np.zeros(len(names)))
        ax.set_title(f"prediction (period {k}): none emitted", fontsize=10)
    else:
        logits = np.asarray(pred.logits, np.float64)
        colours = ["0.65"] * len(names)
        colours[pred.label] = "tab:green"
        ax.barh(y, logits, color=colours)
        ax.set_title(f"golden model, period {k}: {names[pred.label]}", fontsize=10)
    from matplotlib.ticker import MaxNLocator
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    ax.xaxis.set_major_locator(MaxNLocator(4))
    ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
    ax.set_xlabel("head logit (integer)")
