"""The core command set in an environment with only the core dependency (numpy).

A fresh venv (no pip of its own, no site packages) gets numpy at the pinned version and a
wheel of this source tree, both installed by this venv's pip (`pip --python`); the wheel is
built from a copy of the package folders, so the checkout gets no build/ folder. Then the
core commands run there (and the board self-test's modules import), with no torch importable
and none imported, and `efgcn show` fails
with the one-line hint naming the extra. numpy comes from pip's own cache after the first run.
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

# Runs inside the core venv: the commands in-process (one interpreter start), then the check
# that nothing pulled in torch. Prints {command: [rc, stdout, stderr]} as JSON.
SCRIPT = r"""
import contextlib, io, json, sys
from efgcn.cli import main
work, bundle = sys.argv[1], sys.argv[2]
evt = work + "/a.evt"
commands = {
    "config show": ["config", "show", "b-128-100ms", "--json"],
    "events synth": ["events", "synth", evt, "-n", "20000", "--rate", "2e5"],
    "events info": ["events", "info", evt, "--json"],
    "golden run": ["golden", "run", evt, "--model", "synth-b", "--json"],
    "run": ["run", evt, "--backend", "golden", "--model", bundle, "--json"],
    "bundle info": ["bundle", "info", bundle],
}
res = {}
for name, argv in commands.items():
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    res[name] = [rc, out.getvalue(), err.getvalue()]
import efgcn.board, efgcn.cli.board, efgcn.runtime  # the board path: PYNQ's Python, no torch
res["board import"] = [0, "", ""]
res["torch imported"] = sorted(m for m in sys.modules if m.split(".")[0] == "torch")
print(json.dumps(res))
"""

# Runs inside the core venv: a bundle from random integer parameters, with the torch-free
# writer (efgcn.bundle), as a consumer without torch would make one.
MAKE_BUNDLE = r"""
import sys
from efgcn.bundle import write_bundle
from efgcn.config import get_config
from efgcn.golden.quant import random_params
cfg = get_config("b-128-100ms")
write_bundle(sys.argv[1], cfg, random_params(cfg, 7, classes=4), polarity_coding="pm1",
             class_names=["a", "b", "c", "d"])
assert "torch" not in sys.modules
"""


def _pinned(name: str) -> str:
    """`name==version` from requirements.txt, the pins the development venv uses."""
    for line in (REPO / "requirements.txt").read_text().splitlines():
        if re.match(rf"{re.escape(name)}==", line.strip(), re.I):
            return line.strip()
    raise AssertionError(f"{name} is not pinned in requirements.txt")


def _source_copy(dst: Path) -> Path:
    """The files a wheel is built from: pyproject.toml, its readme and license files, and the
    package folders it maps (tool.setuptools.package-dir)."""
    meta = tomllib.loads((REPO / "pyproject.toml").read_text())
    proj = meta["project"]
    files = ["pyproject.toml", proj["readme"], *proj.get("license-files", [])]
    dirs = sorted(set(meta["tool"]["setuptools"]["package-dir"].values()))
    dst.mkdir()
    for f in files:
        shutil.copy2(REPO / f, dst / f)
    for d in dirs:
        shutil.copytree(REPO / d, dst / d, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def _run(cmd, cwd=None) -> subprocess.CompletedProcess:
    """Run `cmd`; the venv's Pythons run isolated (-I) in `cwd`, so the checkout's own efgcn/
    folder is never what they import."""
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=300,
                       cwd=cwd)
    assert r.returncode == 0, f"{cmd}: {r.stdout}\n{r.stderr}"
    return r


@pytest.fixture(scope="module")
def core_venv(tmp_path_factory):
    base = tmp_path_factory.mktemp("core")
    pip = [sys.executable, "-m", "pip"]
    _run([*pip, "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", base / "wheel",
          _source_copy(base / "src")])
    wheel = next((base / "wheel").glob("efgcn-*.whl"))
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv])
    py = venv / "bin" / "python"
    _run([*pip, "--python", py, "install", "-q", "--no-input", _pinned("numpy"), wheel])
    return venv


def test_core_install_has_numpy_only(core_venv):
    py = core_venv / "bin" / "python"
    r = _run([py, "-I", "-c", "import importlib.metadata as m, json; print(json.dumps(sorted("
                        "d.metadata['Name'].lower() for d in m.distributions())))"])
    assert json.loads(r.stdout) == ["efgcn", "numpy"]
    r = subprocess.run([py, "-I", "-c", "import torch"], capture_output=True, text=True)
    assert r.returncode != 0                    # the check below means something


def test_core_commands_run_without_torch(core_venv, tmp_path):
    py, efgcn = core_venv / "bin" / "python", core_venv / "bin" / "efgcn"
    from importlib import metadata
    r = _run([efgcn, "--version"], cwd=tmp_path)
    assert r.stdout.strip() == f"efgcn {metadata.version('efgcn')}"
    bundle = tmp_path / "bundle"
    _run([py, "-I", "-c", MAKE_BUNDLE, bundle], cwd=tmp_path)
    res = json.loads(_run([py, "-I", "-c", SCRIPT, tmp_path, bundle], cwd=tmp_path).stdout)
    assert res.pop("torch imported") == []
    for name, (rc, out, err) in res.items():
        assert rc == 0, f"{name}: {err}"
    assert json.loads(res["config show"][1])["config"]["name"] == "b-128-100ms"
    assert json.loads(res["events info"][1])["events"] == 20000
    golden = json.loads(res["golden run"][1])
    assert golden["events_accepted"] == 20000 and len(golden["predictions"]) >= 3
    run = json.loads(res["run"][1])
    assert run["class_names"] == ["a", "b", "c", "d"] and len(run["predictions"]) >= 3
    assert "4 classes" in res["bundle info"][1]


def test_show_without_matplotlib_is_one_line_naming_the_extra(core_venv, tmp_path):
    efgcn = core_venv / "bin" / "efgcn"
    evt = tmp_path / "a.evt"
    _run([efgcn, "events", "synth", evt, "-n", "100"], cwd=tmp_path)
    r = subprocess.run([efgcn, "show", evt], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr == "efgcn: error: efgcn show needs matplotlib: pip install 'efgcn[plot]'\n"
