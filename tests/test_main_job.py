"""The README's main-job block, run exactly as written, in a fresh copy of the repository.

The block is parsed from README.md (the first ```sh block after the words "main job", the rule
newcomers and CI use), so README and test cannot drift. The copy holds what a fresh clone
holds — the tracked files plus new files git would not ignore, never `out/` or a cache — and
shares this checkout's `.venv`, as after `bash scripts/setup.sh`."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def main_job_block(readme: str) -> str:
    lines = readme.splitlines()
    start = next(i for i, ln in enumerate(lines) if "main job" in ln.lower())
    begin = next(i for i in range(start, len(lines)) if lines[i].startswith("```sh"))
    end = next(i for i in range(begin + 1, len(lines)) if lines[i].startswith("```"))
    return "\n".join(lines[begin + 1:end])


def fresh_copy(dst: Path) -> Path:
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, check=True, capture_output=True).stdout.split(b"\0")
    for f in filter(None, files):
        src = ROOT / os.fsdecode(f)
        if src.is_file():
            (dst / os.fsdecode(f)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / os.fsdecode(f))
    (dst / ".venv").symlink_to(ROOT / ".venv")
    return dst


@pytest.mark.skipif(not (ROOT / ".git").exists() or not (ROOT / ".venv").exists(),
                    reason="needs a git checkout with the set-up .venv")
def test_readme_main_job_classifies_on_a_fresh_copy(tmp_path):
    block = main_job_block((ROOT / "README.md").read_text())
    repo = fresh_copy(tmp_path / "repo")
    assert not (repo / "out").exists()
    r = subprocess.run(["bash", "-e", "-c", block], cwd=repo, capture_output=True, text=True,
                       stdin=subprocess.DEVNULL, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Traceback" not in r.stdout + r.stderr
    assert "random" not in (r.stdout + r.stderr).lower(), "the main job must use a trained model"
    expected = re.search(r"--expect\s+(\S+)", block).group(1).split(",")
    verdicts = re.findall(r"segment (\d+): predicted (\S+), expected (\S+): (\w+)", r.stdout)
    assert [(int(s), p, e) for s, p, e, _ in verdicts] == \
        [(i, c, c) for i, c in enumerate(expected)], r.stdout
    assert all(v == "correct" for *_, v in verdicts)
    lat = re.search(r"hardware latency .*= ([\d.]+) ms", r.stdout)
    assert lat and 0 < float(lat.group(1)) < 100, r.stdout
