"""Command-line conventions (docs/cli.md): results on stdout, warnings and errors on stderr,
the documented exit codes, one line and no traceback for every error a user can cause, a quiet
broken pipe, Ctrl-C, --version, and the --json outputs."""
from __future__ import annotations

import errno
import json
import os
import re
import signal
import subprocess
import sys
import time
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from efgcn import bundle as B
from efgcn import cli
from efgcn.cli import events as cli_events
from efgcn.config import get_config
from efgcn.golden.quant import random_params

REPO = Path(__file__).resolve().parent.parent
EFGCN = [sys.executable, "-m", "efgcn"]
TINY = "tiny-32"


def run_main(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def one_error_line(err: str) -> str:
    """The stderr of a failed command: exactly one line, `efgcn: error: ...`, no traceback."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("efgcn: error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture
def evt(tmp_path, capsys):
    """A short tiny-32 stream (0.6 s of time, 760 output periods)."""
    path = tmp_path / "tiny.evt"
    assert cli.main(["events", "synth", str(path), "--config", TINY, "-n", "3000",
                     "--rate", "5000"]) == 0
    capsys.readouterr()
    return path


@pytest.fixture
def bundle_dir(tmp_path):
    cfg = get_config(TINY)
    return B.write_bundle(tmp_path / "bundle", cfg, random_params(cfg, 1, classes=3),
                          polarity_coding="pm1")


# ---- exit codes, streams -------------------------------------------------------------------
def test_exit_code_constants_match_the_docs():
    doc = (REPO / "docs" / "cli.md").read_text()
    for code in (cli.EXIT_OK, cli.EXIT_ERROR, cli.EXIT_USAGE, cli.EXIT_INTERNAL,
                 cli.EXIT_INTERRUPTED, cli.EXIT_BROKEN_PIPE):
        assert re.search(rf"^\| `{code}` \|", doc, re.M), f"exit code {code} not in docs/cli.md"


def test_version_is_the_package_metadata(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0
    import efgcn
    assert capsys.readouterr().out.strip() == f"efgcn {metadata.version('efgcn')}"
    assert efgcn.__version__ == metadata.version("efgcn")


def test_version_without_metadata_reads_pyproject():
    import tomllib

    from efgcn._version import _from_source_tree
    want = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
    assert _from_source_tree() == want == metadata.version("efgcn")


def test_warnings_on_stderr_results_on_stdout(capsys, evt):
    rc, out, err = run_main(capsys, "run", evt, "--config", TINY, "--classes", "3",
                            "--no-progress")
    assert rc == 0
    assert "efgcn: warning: no --model" in err and "warning" not in out
    assert out.startswith(f"backend golden, config {TINY}: ")


def test_usage_errors_are_argparse_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["run"])
    assert e.value.code == cli.EXIT_USAGE
    assert "usage:" in capsys.readouterr().err


# ---- the errors a user can cause: one line, exit 1, no traceback ------------------------------
def test_missing_file_and_directory(capsys, tmp_path):
    rc, out, err = run_main(capsys, "events", "info", tmp_path / "nope.evt")
    assert rc == cli.EXIT_ERROR and out == ""
    assert "nope.evt" in one_error_line(err)
    (tmp_path / "dir.evt").mkdir()
    rc, _, err = run_main(capsys, "events", "info", tmp_path / "dir.evt")
    assert rc == cli.EXIT_ERROR and "dir.evt" in one_error_line(err)
    rc, _, err = run_main(capsys, "bundle", "info", tmp_path / "nope")
    assert rc == cli.EXIT_ERROR and "nope" in one_error_line(err)


@pytest.mark.parametrize("argv, says", [
    (["-n", "0"], "-n must be at least 1"),
    (["--rate", "0"], "--rate must be > 0"),
    (["--rate", "nan"], "--rate must be > 0"),
])
def test_events_synth_refuses_empty_streams(capsys, tmp_path, argv, says):
    rc, _, err = run_main(capsys, "events", "synth", tmp_path / "a.evt", *argv)
    assert rc == cli.EXIT_ERROR and says in one_error_line(err)
    assert not (tmp_path / "a.evt").exists()


def test_classes_zero(capsys, evt):
    for cmd in (["run"], ["golden", "run"]):
        rc, _, err = run_main(capsys, *cmd, evt, "--config", TINY, "--classes", "0")
        assert rc == cli.EXIT_ERROR and "--classes" in one_error_line(err)


def test_pynq_backend_without_pynq_names_the_extra(capsys, evt, monkeypatch):
    monkeypatch.setitem(sys.modules, "pynq", None)      # not importable, whatever is installed
    rc, _, err = run_main(capsys, "run", evt, "--config", TINY, "--backend", "pynq")
    assert rc == cli.EXIT_ERROR
    assert one_error_line(err) == ("efgcn: error: efgcn run --backend pynq needs pynq: "
                                   "pip install 'efgcn[board]'")


def test_a_missing_optional_module_in_any_command_names_its_extra(capsys, evt, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)
    rc, _, err = run_main(capsys, "show", evt, "--config", TINY, "-o", evt.with_suffix(".png"))
    assert rc == cli.EXIT_ERROR
    assert one_error_line(err).endswith("needs matplotlib: pip install 'efgcn[plot]'")


def _manifest(path: Path) -> dict:
    return json.loads((path / B.MANIFEST).read_text())


def test_bundle_manifest_that_is_a_json_list(capsys, bundle_dir):
    (bundle_dir / B.MANIFEST).write_text("[1, 2, 3]\n")
    rc, _, err = run_main(capsys, "bundle", "info", bundle_dir)
    line = one_error_line(err)
    assert rc == cli.EXIT_ERROR and "manifest.json" in line and "JSON object" in line


def test_bundle_manifest_with_a_string_beta(capsys, bundle_dir, evt):
    m = _manifest(bundle_dir)
    m["config"]["beta"] = "128"
    (bundle_dir / B.MANIFEST).write_text(json.dumps(m))
    for argv in (["bundle", "info", bundle_dir], ["run", evt, "--model", bundle_dir]):
        rc, _, err = run_main(capsys, *argv)
        line = one_error_line(err)
        assert rc == cli.EXIT_ERROR and "config.beta" in line and "'128'" in line


def test_bundle_manifest_with_a_string_layer_integer(capsys, bundle_dir):
    m = _manifest(bundle_dir)
    m["layers"][2]["mult"] = "123"
    (bundle_dir / B.MANIFEST).write_text(json.dumps(m))
    rc, _, err = run_main(capsys, "bundle", "info", bundle_dir)
    assert rc == cli.EXIT_ERROR and "conv3" in one_error_line(err) and "mult" in err


def test_head_integers_out_of_the_format_range(tmp_path, capsys):
    cfg = get_config(TINY)
    qp = random_params(cfg, 2, classes=3)
    # the writer refuses head weights beyond int32 instead of storing int64 ...
    qp.head.weight[1, 5] = 1 << 40
    with pytest.raises(B.BundleError, match="head_weight.*int16 or int32"):
        B.write_bundle(tmp_path / "w", cfg, qp, polarity_coding="pm1")
    # ... and the reader refuses a head whose logits could leave int64 (int64 bias allowed)
    qp = random_params(cfg, 2, classes=3)
    path = B.write_bundle(tmp_path / "b", cfg, qp, polarity_coding="pm1")
    arr = dict(np.load(path / B.ARRAYS))
    arr["head_bias"] = np.array([0, (1 << 63) - 10, 0], np.int64)
    blob = B._npz_bytes(arr)
    (path / B.ARRAYS).write_bytes(blob)
    m = _manifest(path)
    m["arrays"]["head_bias"]["dtype"] = "int64"
    import hashlib
    m["arrays_sha256"] = hashlib.sha256(blob).hexdigest()
    (path / B.MANIFEST).write_text(json.dumps(m))
    rc, _, err = run_main(capsys, "bundle", "info", path)
    line = one_error_line(err)
    assert rc == cli.EXIT_ERROR and "params.npz" in line and "head class 1" in line
    assert "int64" in line


def test_truncated_checkpoint_for_eval_and_resume(capsys, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    with zipfile.ZipFile(run / "checkpoint.pt", "w") as z:      # torch.save's container
        z.writestr("archive/data.pkl", b"x" * 1000)
    data = (run / "checkpoint.pt").read_bytes()
    (run / "checkpoint.pt").write_bytes(data[: len(data) // 2])
    rc, _, err = run_main(capsys, "eval", run, "--no-progress")
    line = one_error_line(err)
    assert rc == cli.EXIT_ERROR and "checkpoint.pt" in line and "truncated" in line
    rc, _, err = run_main(capsys, "train", "--out", run, "--resume", "--no-progress")
    assert rc == cli.EXIT_ERROR and "checkpoint.pt" in one_error_line(err)


def test_unexpected_exception_is_one_line_with_the_debug_hint(capsys, monkeypatch):
    def boom(args):
        raise RuntimeError("something broke\ninside")
    monkeypatch.setattr(cli.config, "_config_list", boom)
    monkeypatch.delenv("EFGCN_DEBUG", raising=False)
    rc, out, err = run_main(capsys, "config", "list")
    assert rc == cli.EXIT_INTERNAL and out == ""
    assert err.strip() == ("efgcn: internal error: RuntimeError: something broke inside (rerun "
                           "with EFGCN_DEBUG=1 for the traceback)")
    monkeypatch.setenv("EFGCN_DEBUG", "1")
    with pytest.raises(RuntimeError):
        cli.main(["config", "list"])


# ---- --json -------------------------------------------------------------------------------
def test_json_outputs_parse_with_the_documented_keys(capsys, evt, bundle_dir):
    doc = (REPO / "docs" / "cli.md").read_text()
    rc, out, _ = run_main(capsys, "events", "info", evt, "--json")
    d = json.loads(out)
    assert rc == 0 and tuple(d) == cli_events.INFO_KEYS
    assert d["records"] == 3000 and d["sensor_w"] == d["sensor_h"] == 32
    rc, out, err = run_main(capsys, "run", evt, "--model", bundle_dir, "--json", "--no-progress")
    r = json.loads(out)
    assert rc == 0 and err == ""                # a bundle: no warning
    assert r["config"] == TINY and r["no_prediction_reason"] is None
    assert len(r["predictions"]) > 100
    assert set(r["predictions"][0]) == {"segment", "period", "end_us", "label", "class", "logits"}
    rc, out, _ = run_main(capsys, "config", "show", "b-128-100ms", "--json")
    c = json.loads(out)
    assert rc == 0 and c["config"]["beta"] == 128 and len(c["layers"]) == 5
    assert c["derived"]["output_period_us"] == 25000.0
    for keys in (d, r, r["predictions"][0], c, c["derived"], c["layers"][1]):
        for k in keys:
            assert f"`{k}`" in doc, f"--json key {k!r} is not documented in docs/cli.md"


def test_zero_predictions_say_why(capsys, tmp_path):
    path = tmp_path / "short.evt"
    run_main(capsys, "events", "synth", path, "--config", TINY, "-n", "20", "--rate", "1e5")
    rc, out, _ = run_main(capsys, "run", path, "--config", TINY)
    assert rc == 0
    assert "0 predictions (the stream spans" in out and "TIME_WINDOW/4 = 800 us" in out
    rc, out, _ = run_main(capsys, "run", path, "--config", TINY, "--json")
    assert "shorter than one output period" in json.loads(out)["no_prediction_reason"]


# ---- real processes: a pipe closed early, Ctrl-C --------------------------------------------
def test_broken_pipe_to_head_is_quiet(evt):
    p1 = subprocess.Popen([*EFGCN, "run", str(evt), "--config", TINY, "--json", "--no-progress"],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p2 = subprocess.Popen(["head", "-1"], stdin=p1.stdout, stdout=subprocess.PIPE)
    p1.stdout.close()                           # head holds the only read end
    first, _ = p2.communicate(timeout=60)
    err = p1.stderr.read().decode()
    rc = p1.wait(timeout=60)
    assert first == b"{\n"
    assert rc == cli.EXIT_BROKEN_PIPE, err      # the JSON (> 200 kB) outgrew the pipe
    assert "efgcn: warning: no --model" in err  # the only line on stderr
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and "Broken" not in err


def test_ctrl_c_prints_one_line_and_exits_130(tmp_path):
    fifo = tmp_path / "never.evt"
    os.mkfifo(fifo)                             # reading blocks until we interrupt it
    # a terminal's Ctrl-C: SIGINT at its default in the child, even where this test process
    # inherited it ignored (a child of such a process keeps ignoring it: the run hangs)
    p = subprocess.Popen([*EFGCN, "events", "info", str(fifo)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while True:                                 # wait until efgcn has the FIFO open for reading
        try:
            fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
            break
        except OSError as e:
            assert e.errno == errno.ENXIO and time.monotonic() < deadline and p.poll() is None
            time.sleep(0.05)
    try:
        time.sleep(0.2)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
    finally:
        os.close(fd)
    assert p.returncode == cli.EXIT_INTERRUPTED
    assert out == "" and err == "efgcn: interrupted\n"


def test_python_dash_m_efgcn_is_the_same_entry_point():
    r = subprocess.run([*EFGCN, "--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == f"efgcn {metadata.version('efgcn')}"


def test_require_names_the_extra_and_does_not_hide_a_broken_module(tmp_path, monkeypatch):
    from efgcn._optional import MissingDependency, require
    assert require("json", "dev").dumps([1]) == "[1]"
    with pytest.raises(MissingDependency, match=r"^efgcn show needs matplotlib: "
                                                r"pip install 'efgcn\[plot\]'$"):
        monkeypatch.setitem(sys.modules, "matplotlib", None)
        require("matplotlib", what="efgcn show")
    # a module that is installed but fails on an import of its own is not "missing"
    import importlib

    def broken(name):
        raise ModuleNotFoundError("No module named 'its_own_dependency'",
                                  name="its_own_dependency")
    monkeypatch.setattr(importlib, "import_module", broken)
    with pytest.raises(ModuleNotFoundError, match="its_own_dependency"):
        require("half_installed", "dev")
