"""`efgcn show` (window PNG, animation) and `efgcn plot bench` (figures from the committed
results). Small synthetic streams on tiny-32 (TIME_WINDOW 3.2 ms), small figures: fast."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("matplotlib")
from PIL import Image  # noqa: E402  (matplotlib depends on Pillow)

from efgcn import events as E  # noqa: E402
from efgcn.bench import synthetic_events  # noqa: E402
from efgcn.cli import main  # noqa: E402
from efgcn.config import get_config  # noqa: E402
from efgcn.golden import pipeline, quant  # noqa: E402
from efgcn.plots import results as R  # noqa: E402
from efgcn.plots import show as S  # noqa: E402

CFG = get_config("tiny-32")                     # 32 x 32 sensor, beta 32, TW 3200 us


@pytest.fixture(scope="module")
def stream():
    """About 10 ms of events (three windows and a bit) starting at t = 1000 us."""
    ev = synthetic_events(CFG, 3000, seed=1, rate_hz=3e5)
    ev["t"] += np.uint64(1000)
    return ev


@pytest.fixture(scope="module")
def evt_file(stream, tmp_path_factory):
    path = tmp_path_factory.mktemp("show") / "stream.evt"
    E.write_evt(path, stream, CFG.sensor_w, CFG.sensor_h)
    return path


def test_render_window_png_size_and_counts(stream, tmp_path):
    out = tmp_path / "w.png"
    info = S.render_window(stream, CFG, out, window=1, figsize=(8, 5), dpi=50, max_edges=300)
    assert Image.open(out).size == (400, 250)
    t = stream["t"].astype(np.int64)
    t0 = int(t.min()) + CFG.time_window_us                       # window 1
    assert info["t0_us"] == t0 and info["window"] == 1
    assert info["events"] == int(((t >= t0) & (t < t0 + CFG.time_window_us)).sum())
    assert info["event_edges"] > 300 and info["event_edges_drawn"] == 300


def test_render_window_t0_and_bad_windows(stream, tmp_path):
    t = stream["t"].astype(np.int64)
    info = S.render_window(stream, CFG, tmp_path / "t.png", t0_us=5000, figsize=(6, 4), dpi=40)
    assert info["t0_us"] == 5000 and info["window"] is None
    assert info["events"] == int(((t >= 5000) & (t < 8200)).sum())
    n = (int(t.max()) - int(t.min())) // CFG.time_window_us + 1   # from the first event
    with pytest.raises(S.ShowError, match=f"windows 0..{n - 1}"):
        S.render_window(stream, CFG, tmp_path / "x.png", window=n)
    with pytest.raises(S.ShowError, match="not both"):
        S.render_window(stream, CFG, tmp_path / "x.png", window=0, t0_us=5000)


def test_cli_show_window(evt_file, tmp_path, capsys):
    out = tmp_path / "cli.png"
    assert main(["show", str(evt_file), "--config", "tiny-32", "--window", "2", "-o",
                 str(out)]) == 0
    assert "window 2" in capsys.readouterr().out
    assert Image.open(out).size == (1700, 1000)
    rc = main(["show", str(evt_file), "--config", "tiny-32", "--window", "99", "-o", str(out)])
    err = capsys.readouterr().err
    assert rc != 0 and err.count("\n") == 1 and "window 99 does not exist" in err
    assert str(evt_file) in err
    rc = main(["show", str(evt_file), "--config", "tiny-32", "--model", "synth-b"])
    assert rc != 0 and "use it with --animate" in capsys.readouterr().err


def test_animation_gif_frames(stream, tmp_path):
    out = tmp_path / "a.gif"
    info = S.animate(stream, CFG, out, frames=5, dpi=30)
    with Image.open(out) as im:
        assert im.n_frames == 5
    step = CFG.time_window_us // 4
    first = int(stream["t"].min()) // step
    assert info["periods"] == list(range(first, first + 5))
    # more frames asked than the stream has periods: one frame per period holding events
    short = stream[stream["t"] < 4000]
    info = S.animate(short, CFG, out, frames=1000, dpi=20)
    n = int(short["t"].max()) // step - first + 1
    with Image.open(out) as im:
        assert im.n_frames == n == info["frames"]


def test_animation_predictions_match_golden(stream, tmp_path):
    qp = quant.random_params(CFG, 0, classes=3)
    model = S.Model(qp, ["a", "b", "c"])
    still = tmp_path / "last.png"
    info = S.animate(stream, CFG, tmp_path / "m.gif", frames=6, t0_us=4000, model=model,
                     dpi=30, still=still)
    assert still.exists()
    ev = stream[stream["t"] >= 4000]
    end = (info["periods"][-1] + 1) * (CFG.time_window_us // 4)
    run = pipeline.run(CFG, qp, events=E.concat(ev[ev["t"] < end], E.advance(end)))
    want = {p.period: p.label for p in run.predictions}
    assert info["predictions"] == {k: want[k] for k in info["periods"] if k in want}
    assert len(info["predictions"]) >= 4


def _samples():
    """Two tiny-32 samples (0 <= t < TW each), as efgcn data sample writes them."""
    out = []
    for seed in (2, 3):
        ev = synthetic_events(CFG, 400, seed=seed, rate_hz=1.5e5)
        out.append(ev[ev["t"] < CFG.time_window_us])
    return out


def test_sample_mode_stream_windows_are_its_samples(tmp_path):
    from efgcn.model.graphs import sample_stream
    s1, s2 = _samples()
    stream = sample_stream(CFG, [s1, s2])                 # events, ADVANCE(TW), RESET, ...
    for k, s in enumerate((s1, s2)):
        info = S.render_window(stream, CFG, tmp_path / "s.png", window=k, figsize=(6, 4),
                               dpi=30)
        assert info["events"] == len(s) and info["n_windows"] == 2
    qp = quant.random_params(CFG, 1, classes=3)
    rec = S.recording(stream, CFG)
    step = CFG.time_window_us // 4
    ends = S.frame_ends(rec, CFG, frames=20)               # the animation's frames
    assert ends == [step * (k + 1) for k in range(8)]      # 4 output periods per sample
    got = S.predictions(rec, CFG, S.Model(qp, ["a", "b", "c"]), 0, ends[-1])
    run = pipeline.run(CFG, qp, events=stream)             # the core resets between samples
    # period 4 of a sample: the RESET flush's period after its window, where the next
    # sample's frames are
    want = {4 * p.seg + p.period: p.label for p in run.predictions if p.period < 4}
    assert {k: p.label for k, p in got.items()} == want and len(want) == 8


def test_animation_bad_output(stream, tmp_path):
    with pytest.raises(S.ShowError, match="expected .gif or .mp4"):
        S.animate(stream, CFG, tmp_path / "a.avi", frames=2)
    with pytest.raises(S.ShowError, match="frames must be >= 1"):
        S.animate(stream, CFG, tmp_path / "a.gif", frames=0)
    from matplotlib.animation import FFMpegWriter
    if not FFMpegWriter.isAvailable():
        with pytest.raises(S.ShowError, match="a.mp4: writing .mp4 needs ffmpeg"):
            S.animate(stream, CFG, tmp_path / "a.mp4", frames=2)
    else:
        S.animate(stream, CFG, tmp_path / "a.mp4", frames=2, dpi=20)
        assert (tmp_path / "a.mp4").stat().st_size > 0


def test_show_without_matplotlib_one_line_hint(evt_file, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)          # import fails
    rc = main(["show", str(evt_file), "--config", "tiny-32", "-o", str(tmp_path / "n.png")])
    err = capsys.readouterr().err
    assert rc != 0 and err.count("\n") == 1
    assert "matplotlib" in err and "[plot]" in err and "Traceback" not in err


def test_show_is_torch_free(evt_file, tmp_path):
    code = ("import sys; from efgcn.cli import main; "
            f"rc = main(['show', {str(evt_file)!r}, '--config', 'tiny-32', '-o', "
            f"{str(tmp_path / 'f.png')!r}]); "
            "assert rc == 0; assert 'torch' not in sys.modules, 'torch imported'")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)


# ---- benchmark plots ------------------------------------------------------------------------

def test_plot_bench_from_committed_results(tmp_path, capsys):
    assert main(["plot", "bench", "--out", str(tmp_path)]) == 0
    for name, size in (("latency.png", (1755, 754)), ("busy.png", (1430, 676)),
                       ("resources.png", (1950, 806))):
        assert Image.open(tmp_path / name).size == size
    assert "latency.png" in capsys.readouterr().out


def test_committed_results_hold_the_readme_figures():
    """The committed data (transcribed from README.md's tables) as the plots read it."""
    from efgcn.plots.bench import busy_rows, latency_groups
    top = R.load(R.RESULTS_DIR / R.TOP, "bench_top")
    lat = R.load(R.RESULTS_DIR / R.LATENCY, "bench_latency")
    groups = {g[0]: g for g in latency_groups(top, lat, R.paper_latency_ms())}
    # the 256 presets differ in -sparse-overlap's figures (by < 1 %), so each has its group
    assert list(groups) == ["S-128", "B-128", "L-128", "S-256", "B-256", "L-256"]
    assert groups["B-128"][1][:6] == [4.43, 1.82, 1.82, 0.91, 0.47, 0.21]
    # README: -sparse-overlap (bench dense, 1.35 M ev/s), -proj (worst case, 1.35 M ev/s)
    assert [round(v, 3) for v in groups["B-128"][1][6:]] == [0.237, 0.367, 0.678, 0.349]
    assert groups["L-128"][2] == 7.03 and groups["L-256"][2] == (4.42, 4.43)
    loads = {(r["config"], r["layer"]): round(100 * r["load"], 1) for r in busy_rows()}
    assert max(loads.values()) == 94.4                           # README: worst load 94.4 %
    assert loads[("l-128-100ms", "conv3")] == 94.4
    assert all(loads[("s-256-50ms", f"conv{k}")] == 94.4 for k in range(2, 6))
    # a bench_top row that holds RTL-measured busy cycles is shown next to the formula
    doc = {"results": [{"config": "l-128-100ms", "busy_last_channel": {"conv3": 589_833}}]}
    rows = {(r["config"], r["layer"]): r for r in busy_rows(measured=doc)}
    assert rows[("l-128-100ms", "conv3")]["measured"] == rows[("l-128-100ms", "conv3")]["busy"]
    assert rows[("l-128-100ms", "conv2")]["measured"] is None


def test_committed_estimate_holds_the_readme_figures(tmp_path):
    """The committed yosys estimate as the resources plot reads it (README's whole-core row);
    a flattened run (no per-instance numbers) is refused with the row it lacks."""
    est = R.estimate()
    assert est["config"] == "b-128-100ms"
    assert [est["total"]["ours"][k] for k in R.RESOURCE_KINDS] == [35234, 17451, 136.5, 202]
    assert est["ours"]["u_feature_mem5"]["ff"] == 1585 and len(est["ours"]) == 15
    doc = json.loads((R.RESULTS_DIR / R.RESOURCES).read_text())
    doc["top_join"]["u_sync_conv5"] = None
    bad = tmp_path / "flat.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(R.ResultsError, match="u_sync_conv5 has no resources"):
        R.estimate(bad)


def test_results_update_merges_and_load_names_the_field(tmp_path):
    path = tmp_path / "lat.json"
    row = {"config": "b-128-100ms", "schedule": "skip", "case": "dense", "latency_ms": 4.5,
           "measured": "x"}
    R.update(path, "bench_latency", [row, {**row, "case": "0.3", "latency_ms": 1.0}])
    R.update(path, "bench_latency", [{**row, "latency_ms": 4.4, "measured": "y"}])
    rows = R.load(path, "bench_latency")["results"]
    assert sorted((r["case"], r["latency_ms"], r["measured"]) for r in rows) == \
        [("0.3", 1.0, "x"), ("dense", 4.4, "y")]
    doc = json.loads(path.read_text())
    doc["results"][0].pop("latency_ms")
    path.write_text(json.dumps(doc))
    with pytest.raises(R.ResultsError, match=r"lat.json: results\[0\] has no field 'latency_ms'"):
        R.load(path, "bench_latency")
    with pytest.raises(R.ResultsError, match="field 'benchmark'"):
        R.load(R.RESULTS_DIR / R.TOP, "bench_latency")


def test_results_rows_from_the_scripts_raw_results():
    """The shapes scripts/bench_top.py and bench_latency.py collect become result rows."""
    top = [{"config": "tiny-32", "sim": "verilator", "throughput_cycles_per_event": 15.0,
            "latency_ms": 0.01, "latency_cycles": 2000, "m": {"conv2": 1},
            "busy_last_channel": {"conv2": 585}, "budget_cycles": {"conv2": 16000}},
           {"config": "tiny-32", "sim": "icarus", "throughput_cycles_per_event": 15.0,
            "latency_ms": 0.01}]
    rows = R.top_rows(top, "today")
    assert len(rows) == 1 and rows[0]["cycles_per_event"] == 15.0
    assert rows[0]["busy_last_channel"] == {"conv2": 585} and rows[0]["measured"] == "today"
    lat = [{"base": "tiny-32", "schedule": "overlap", "cases": [
        {"case": "dense", "latency_ms": 0.005, "latency_cycles": 1000}]},
        {"base": "tiny-32", "schedule": "paper", "cases": [{"case": "dense", "latency_ms": 1}]}]
    assert R.latency_rows(lat, "today") == [
        {"config": "tiny-32", "schedule": "overlap", "case": "dense", "latency_ms": 0.005,
         "latency_cycles": 1000, "measured": "today"}]
