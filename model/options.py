"""Options of `efgcn train` (torch-free, so the command line starts fast)."""
from __future__ import annotations

import dataclasses
import sys


class TrainOptionError(ValueError):
    """A training option out of its range (one line naming the option)."""


# Integer options that may be None (None: the dataset's default, or no limit).
_OPTIONAL = {"epochs", "qat_epochs", "max_train", "max_test", "golden_max"}


@dataclasses.dataclass
class TrainConfig:
    dataset: str = "synth"
    root: str = "out/data/synth"
    variant: str = "b"
    bits: str = "8"                 # "8", "7", "6", "6+8" (6-bit features, 8-bit head), or 5 widths "8,8,8,6,6"
    pol: str = "pm1"
    zero_point: str = "relu"
    # None: the dataset's default schedule (SCHEDULES below)
    epochs: int | None = None       # float epochs
    qat_epochs: int | None = None
    batch_size: int = 32
    lr: float | None = None
    gamma: float | None = None      # ExponentialLR per epoch
    qat_lr: float | None = None
    qat_gamma: float | None = None
    weight_decay: float = 0.0
    dropout: float = 0.1
    flip: bool | None = None        # None: the dataset's default
    rotate_deg: float = 15.0
    augment: bool = True
    aug_refresh: float | None = None  # fraction of the training set re-augmented each epoch
    workers: int = 0                # background processes building augmented graphs
    calib_batches: int = 8
    observe_qat_epochs: int = -1    # QAT epochs with observers updating (-1: half of them)
    max_train: int | None = None
    max_test: int | None = None
    golden: bool = True             # integer (golden) evaluation of the exported bundle
    golden_max: int | None = None   # samples for it (None: the whole test set)
    seed: int = 0
    device: str = "auto"
    threads: int = 1
    out: str = "out/runs/run"
    cache: str | None = "out/graph-cache"
    progress: bool = True
    window_start: str = "first"

    def __post_init__(self):
        """Refuse nonsense at once, one line naming the option (as `efgcn train` spells it)."""
        def bad(name, why):
            raise TrainOptionError(f"--{name.replace('_', '-')} {why}, got "
                                   f"{getattr(self, name)!r}")
        for name, low in (("epochs", 0), ("qat_epochs", 0), ("batch_size", 1), ("max_train", 1),
                          ("max_test", 1), ("golden_max", 1), ("workers", 0),
                          ("calib_batches", 1), ("observe_qat_epochs", -1), ("threads", 1)):
            v = getattr(self, name)
            if v is None and name in _OPTIONAL:
                continue
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                bad(name, f"must be an integer >= {low}")
        for name in ("lr", "gamma", "qat_lr", "qat_gamma"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and 0 < v < float("inf")):
                bad(name, "must be a positive number")
        if not 0 <= self.weight_decay < float("inf"):
            bad("weight_decay", "must be >= 0")
        if not 0 <= self.dropout < 1:
            bad("dropout", "must be in [0, 1)")
        if not 0 <= self.rotate_deg <= 180:
            bad("rotate_deg", "must be in 0..180 degrees")
        if self.aug_refresh is not None and not 0 < self.aug_refresh <= 1:
            bad("aug_refresh", "must be a fraction in (0, 1]")
        for name, allowed in (("variant", ("s", "b", "l")), ("pol", ("pm1", "01")),
                              ("zero_point", ("relu", "messages")),
                              ("window_start", ("first", "zero"))):
            if getattr(self, name) not in allowed:
                bad(name, f"must be one of {', '.join(allowed)}")
        self.bit_widths()                     # raises for a bad --bits

    def resolved(self) -> "TrainConfig":
        """This configuration with every None replaced by the dataset's default schedule."""
        sched = SCHEDULES.get(self.dataset, SCHEDULES["paper"])
        return dataclasses.replace(self, **{k: v for k, v in sched.items()
                                            if getattr(self, k) is None})

    def bit_widths(self) -> tuple[tuple[int, ...], int]:
        """(conv bits, head bits)."""
        b = str(self.bits)
        try:
            if "+" in b:
                feat, head = b.split("+")
                conv, head = (int(feat),) * 5, int(head)
            elif "," in b:
                conv, head = tuple(int(v) for v in b.split(",")), 8
            else:
                conv, head = (int(b),) * 5, int(b)
        except ValueError:
            raise TrainOptionError(f"--bits must be 8, 7, 6, 6+8 or 5 widths like 8,8,8,6,6, "
                                   f"got {b!r}") from None
        if len(conv) != 5:
            raise TrainOptionError(f"--bits with commas needs 5 widths, got {b!r}")
        if any(w not in (6, 7, 8) for w in conv) or head not in range(2, 9):
            raise TrainOptionError(f"--bits: conv widths must be 6, 7 or 8 and the head's "
                                   f"2..8 (the RTL's codes), got {b!r}")
        return conv, head


# Default schedules: the paper's (100 float + 50 QAT epochs, Adam, ExponentialLR) for the
# recorded datasets, and a short one that reaches the acceptance figures on the synthetic
# task on a 2-core machine (README, "Model").
SCHEDULES = {
    "paper": {"epochs": 100, "qat_epochs": 50, "lr": 1e-3, "gamma": 0.97, "qat_lr": 2e-4,
              "qat_gamma": 0.95, "aug_refresh": 1.0},
    "synth": {"epochs": 24, "qat_epochs": 6, "lr": 3e-3, "gamma": 0.92, "qat_lr": 3e-4,
              "qat_gamma": 0.85, "aug_refresh": 0.25},
}


def progress_bar(enabled: bool):
    """A tqdm factory (bars on stderr), or None when disabled."""
    if not enabled:
        return None
    from tqdm import tqdm

    def bar(it, desc="", total=None, leave=False):
        return tqdm(it, desc=desc, total=total, leave=leave, dynamic_ncols=True, file=sys.stderr,
                    mininterval=1.0)
    return bar
