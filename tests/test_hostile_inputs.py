"""The hostile inputs of issue 13, walked through the command line one by one: long gaps and
streams without events are processed in bounded time and give a result; bad files, configs and
bundles give exactly one `efgcn: error:` line naming the file or field, never a traceback.
(Flags, manifests, checkpoints and Ctrl-C are walked through in tests/test_cli.py and
tests/test_train.py.)"""
from __future__ import annotations

import json
import shutil
import time

import numpy as np
import pytest

from efgcn import cli
from efgcn import events as E
from efgcn.models import path as shipped

GAP_US = {"20 s": 20_000_000, "2^31 - 1 us": (1 << 31) - 1, "2^32 us": 1 << 32,
          "2^40 us": 1 << 40}


def run(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return rc, out, err


def error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("efgcn: error: "), err
    return lines[0]


@pytest.mark.parametrize("gap", sorted(GAP_US))
def test_a_long_gap_is_processed_in_bounded_time(capsys, tmp_path, gap):
    f = tmp_path / "gap.txt"
    t1 = 5 + GAP_US[gap]
    f.write_text(f"10 12 5 1\n11 12 {t1} 0\nadvance {t1 + 100_000}\n")
    t0 = time.process_time()
    rc, out, err = run(capsys, "golden", "run", "--model", "synth-b", "--json", "--no-progress", f)
    assert rc == 0, err
    res = json.loads(out)
    assert res["events_accepted"] == 2 and not any(res["refused"].values())
    assert time.process_time() - t0 < 20
    periods = sum(p["count"] for p in res["predictions"])
    # the first event's period, the silence in between, the second event's and the one after
    assert periods >= 2 and res["output_grids"] == periods


@pytest.mark.parametrize("body,grids", [("", 0), ("advance 100000\n", 0),
                                        ("advance 0\nadvance 100000\n", 4), ("reset\n", 0),
                                        ("advance 0\nreset\n", 1)])
def test_streams_without_events_give_a_result(capsys, tmp_path, body, grids):
    f = tmp_path / "none.txt"
    f.write_text(body)
    rc, out, err = run(capsys, "golden", "run", "--model", "synth-b", "--json", f)
    assert rc == 0, err
    res = json.loads(out)
    assert res["events_accepted"] == 0 and res["output_grids"] == grids


def test_zero_predictions_say_why_in_text_mode(capsys, tmp_path):
    f = tmp_path / "none.txt"
    f.write_text("")
    rc, out, _ = run(capsys, "golden", "run", "--model", "synth-b", f)
    assert rc == 0 and "0 predictions: the stream has no EVENT or ADVANCE record" in out


@pytest.mark.parametrize("line,field", [("200 3 10 1", "field x = 200 outside the sensor width"),
                                        ("3 3 10 2", "field p: polarity 2"),
                                        ("3 3 -4 1", "field t = -4 is negative")])
def test_bad_records_name_the_file_line_and_field(capsys, tmp_path, line, field):
    f = tmp_path / "bad.txt"
    f.write_text(f"1 1 5 0\n{line}\n")
    rc, _, err = run(capsys, "golden", "run", "--model", "synth-b", f)
    assert rc == 1
    msg = error_line(err)
    assert f"{f}:2:" in msg and field in msg


def test_backwards_timestamps_name_the_record(capsys, tmp_path):
    f = tmp_path / "back.evt"
    E.write_events(f, E.make_events([1, 2], [1, 2], [1000, 1000], [0, 1]), 128, 128)
    data = bytearray(f.read_bytes())
    data[32 + 14:32 + 14 + 8] = (900).to_bytes(8, "little")          # record 1: t = 900
    f.write_bytes(bytes(data))
    rc, _, err = run(capsys, "events", "info", f)
    assert rc == 1 and "record 1: field t: timestamp 900 goes backwards" in error_line(err)


def test_a_truncated_event_file(capsys, tmp_path):
    f = tmp_path / "cut.evt"
    E.write_events(f, E.make_events([1, 2], [1, 2], [1, 2], [0, 1]), 128, 128)
    f.write_bytes(f.read_bytes()[:-3])
    rc, _, err = run(capsys, "events", "info", f)
    assert rc == 1 and "truncated" in error_line(err) and str(f) in err


def test_an_over_budget_configuration_is_refused_with_its_load(capsys):
    rc, _, err = run(capsys, "config", "show", "b-128-10ms-m1")
    msg = error_line(err)
    assert rc == 1 and "conv2" in msg and "% load" in msg


@pytest.mark.parametrize("edit,field", [
    (lambda m: m["polarity"].update(code=[1]), "polarity"),
    (lambda m: m["layers"][2].update(zp_in="0"), "zp_in"),
    (lambda m: m.update(classes=-1), "classes")])
def test_a_damaged_bundle_names_the_field(capsys, tmp_path, edit, field):
    b = tmp_path / "bundle"
    shutil.copytree(shipped("synth-b"), b)
    man = json.loads((b / "manifest.json").read_text())
    edit(man)
    (b / "manifest.json").write_text(json.dumps(man))
    f = tmp_path / "one.txt"
    f.write_text("1 1 5 0\n")
    rc, _, err = run(capsys, "golden", "run", "--model", b, f)
    msg = error_line(err)
    assert rc == 1 and field in msg and "manifest.json" in msg


def test_a_bundle_with_foreign_arrays_is_refused(capsys, tmp_path):
    b = tmp_path / "bundle"
    shutil.copytree(shipped("synth-b"), b)
    arr = dict(np.load(b / "params.npz"))
    arr["head_bias"] = arr["head_bias"].astype(np.int64) + (1 << 40)
    np.savez(b / "params.npz", **arr)
    f = tmp_path / "one.txt"
    f.write_text("1 1 5 0\n")
    rc, _, err = run(capsys, "golden", "run", "--model", b, f)
    assert rc == 1 and "params.npz" in error_line(err)
