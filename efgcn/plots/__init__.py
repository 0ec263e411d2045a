"""Pictures: `efgcn show` (event windows, event graphs, animations) and the benchmark plots.

Everything here needs matplotlib (the `plot` extra) but not torch. `pyplot()` is the one place
that imports it, so a missing extra is one clear line (efgcn._optional), not a traceback.
"""
from __future__ import annotations


def pyplot(what: str = "plotting"):
    """matplotlib.pyplot on the non-interactive Agg backend; MissingDependency naming the
    `plot` extra when matplotlib is not installed."""
    from efgcn._optional import require
    matplotlib = require("matplotlib", "plot", what)
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt
