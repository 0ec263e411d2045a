"""Profile-guided native builds: the harness compiled twice by GCC, the second time with the
branch and call counts of a training run of the first.

    from efgcn.sim import pgo, native
    nb = pgo.build(cfg, params)                 # cached like any build (efgcn.sim.build)
    res = native.run(cfg, params, beats, native_build=nb)

The training stream is fixed (TRAINING: synthetic-dataset events at the paper's highest
rate over an eighth of a window, at full input speed, then a flush), so the profile, and the
optimised build's cache key, depend only on the sources, the flags and this module's
TRAINING text. It is not the benchmark's stream (efgcn.sim.speed uses efgcn.bench's
generator and seed), so the speed figure is not measured on the stream it was trained on.
The instrumented build is deleted once the optimised one exists.
"""
from __future__ import annotations

import fcntl
import shutil

from efgcn.sim import build as B
from efgcn.sim import native, streams

# what the profile is made from; change the text when the stream changes (it keys the build)
TRAINING = "realistic_events(rate 1.35e6, seed 97), first 1/8 window, + flush, pace max"


def training_beats(cfg):
    ev = streams.realistic_events(cfg, streams.PAPER_RATES_HZ[2], windows=1, seed=97)
    return streams.with_flush(cfg, ev[ev["t"] < ev["t"][0] + cfg.time_window_us // 8])


def build(cfg, params, flags=B.DEFAULT_FLAGS, log=None) -> B.NativeBuild:
    """The native build of (cfg, params) with `flags`, optimised with a GCC profile of the
    TRAINING run. build_s counts both compiles and the training run."""
    flags = tuple(flags)
    hw = B.hw_sources(cfg, params)
    B.setup_verilator()
    use_flags = flags + B.PGO_USE
    folder = B.build_folder(hw, use_flags, TRAINING)
    if (folder / "obj" / B.EXE).is_file():
        return B.build(hw, use_flags, profile=(TRAINING, folder), log=log)   # cached
    folder.parent.mkdir(parents=True, exist_ok=True)
    with open(folder.parent / f".{folder.name}.pgo.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)      # one trainer per key: .gcda files accumulate
        if (folder / "obj" / B.EXE).is_file():
            return B.build(hw, use_flags, profile=(TRAINING, folder), log=log)
        gen = B.build(hw, flags + B.PGO_GENERATE, log=log)
        for old in (gen.folder / "obj").glob("*.gcda"):
            old.unlink()                      # counts of an earlier, interrupted training
        train = native.run(cfg, params, training_beats(cfg), native_build=gen)
        if log:
            log(f"trained on {train.cycles:,} cycles in {train.wall_s:.1f} s")
        nb = B.build(hw, use_flags, profile=(TRAINING, gen.folder / "obj"), log=log)
        shutil.rmtree(gen.folder, ignore_errors=True)
        return B.NativeBuild(nb.exe, nb.folder, nb.key, nb.flags,
                             gen.build_s + train.wall_s + nb.build_s, False)
