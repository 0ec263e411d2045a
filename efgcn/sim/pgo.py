"""Profile-guided native builds: the harness compiled twice, the second time with the branch
and call counts of a training run of the first (GCC's -fprofile-generate/-use, or clang's
-fprofile-instr-generate/-use with llvm-profdata, by efgcn.sim.build.compiler()).

    from efgcn.sim import pgo, native
    nb = pgo.build(cfg, params)                 # cached like any build (efgcn.sim.build)
    res = native.run(cfg, params, beats, native_build=nb)

The training stream is fixed (TRAINING: synthetic-dataset events at the paper's highest
rate over an eighth of a window, at full input speed, then a flush), so the profile, and the
optimised build's cache key, depend only on the sources, the flags, the compiler and this
module's TRAINING text. It is not the benchmark's stream (efgcn.sim.speed uses efgcn.bench's
generator and seed), so the speed figure is not measured on the stream it was trained on.
The instrumented build is deleted once the optimised one exists.
"""
from __future__ import annotations

import fcntl
import shutil
import subprocess

from efgcn.sim import build as B
from efgcn.sim import native, streams

# what the profile is made from; change the text when the stream changes (it keys the build)
TRAINING = "realistic_events(rate 1.35e6, seed 97), first 1/8 window, + flush, pace max"
PROFDATA = "efgcn.profdata"          # clang: the merged profile, in the build's object folder

STAGE_FLAGS = {
    ("gcc", "generate"): ("-CFLAGS", "-fprofile-generate", "-LDFLAGS", "-fprofile-generate"),
    ("gcc", "use"): ("-CFLAGS", "-fprofile-use", "-CFLAGS", "-fprofile-correction",
                     "-CFLAGS", "-Wno-missing-profile"),
    ("clang", "generate"): ("-CFLAGS", "-fprofile-instr-generate",
                            "-LDFLAGS", "-fprofile-instr-generate"),
    # the compile runs in the object folder, where build() puts the profile
    ("clang", "use"): ("-CFLAGS", f"-fprofile-instr-use={PROFDATA}",
                       "-CFLAGS", "-Wno-profile-instr-unprofiled"),
}


def training_beats(cfg):
    ev = streams.realistic_events(cfg, streams.PAPER_RATES_HZ[2], windows=1, seed=97)
    return streams.with_flush(cfg, ev[ev["t"] < ev["t"][0] + cfg.time_window_us // 8])


def use_flags(flags, cxx: str) -> tuple[str, ...]:
    """The Verilator flags of the optimised build of `flags`."""
    return tuple(flags) + STAGE_FLAGS[(cxx, "use")]


def build(cfg, params, flags=B.DEFAULT_FLAGS, log=None) -> B.NativeBuild:
    """The native build of (cfg, params) with `flags`, optimised with a profile of the
    TRAINING run. build_s counts both compiles and the training run."""
    cxx = B.compiler()
    hw = B.hw_sources(cfg, params)
    B.setup_verilator()
    final = use_flags(flags, cxx)
    folder = B.build_folder(hw, B.with_compiler(final, cxx), TRAINING)
    if (folder / "obj" / B.EXE).is_file():
        return B.build(hw, final, profile=(TRAINING, folder), log=log)        # cached
    folder.parent.mkdir(parents=True, exist_ok=True)
    with open(folder.parent / f".{folder.name}.pgo.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)      # one trainer per key: counts accumulate
        if (folder / "obj" / B.EXE).is_file():
            return B.build(hw, final, profile=(TRAINING, folder), log=log)
        gen = B.build(hw, tuple(flags) + STAGE_FLAGS[(cxx, "generate")], log=log)
        for old in [*(gen.folder / "obj").glob("*.gcda"), *gen.folder.glob("*.profraw")]:
            old.unlink()                      # counts of an earlier, interrupted training
        train = native.run(cfg, params, training_beats(cfg), native_build=gen)
        if log:
            log(f"trained on {train.cycles:,} cycles in {train.wall_s:.1f} s")
        prof = gen.folder / "obj"
        if cxx == "clang":                    # the run wrote default.profraw in its folder
            res = subprocess.run(["llvm-profdata", "merge", "-o", str(prof / PROFDATA),
                                  *map(str, gen.folder.glob("*.profraw"))],
                                 capture_output=True, text=True)
            if res.returncode:
                raise B.SimError(f"llvm-profdata merge failed: {' '.join(res.stderr.split())}")
        nb = B.build(hw, final, profile=(TRAINING, prof), log=log)
        shutil.rmtree(gen.folder, ignore_errors=True)
        return B.NativeBuild(nb.exe, nb.folder, nb.key, nb.flags, nb.compiler,
                             gen.build_s + train.wall_s + nb.build_s, False)
