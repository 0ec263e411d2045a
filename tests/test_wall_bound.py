"""The pytest-level wall-clock bound behind the testbench watchdogs (pyproject's pytest-timeout
settings): a test stuck waiting on a simulator subprocess fails with "Timeout" and the
subprocess is killed, not left running after the test."""
from __future__ import annotations

import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
INI = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]

HUNG = '''
import subprocess, sys

def test_a_simulator_that_never_ends(tmp_path):
    # stands in for cocotb_tools' subprocess.run of a simulator that hangs
    subprocess.run([sys.executable, "-c",
                    "import os, time; open({pid!r}, 'w').write(str(os.getpid())); time.sleep(300)"])
'''


def test_the_default_suite_has_a_per_test_bound():
    assert 0 < int(INI["timeout"]) <= 900
    assert INI["timeout_method"] == "signal"


def test_a_hung_simulator_run_fails_and_its_process_is_killed(tmp_path):
    pytest.importorskip("pytest_timeout")
    pid_file = tmp_path / "child.pid"
    (tmp_path / "test_hung.py").write_text(HUNG.format(pid=str(pid_file)))
    t0 = time.monotonic()
    # the repository's method, a 3 s limit instead of its 900 s
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        "-o", "timeout=3", "-o", f"timeout_method={INI['timeout_method']}",
                        str(tmp_path / "test_hung.py")],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120)
    took = time.monotonic() - t0
    assert r.returncode == 1, r.stdout + r.stderr
    assert "Timeout" in r.stdout, r.stdout
    assert took < 60, f"the bound did not stop the test ({took:.0f} s)"
    pid = int(pid_file.read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)        # the simulator stand-in is gone (killed and reaped)
