"""Look inside the figures a command saves: every ``Figure.savefig`` of the block is captured with
its file name, so a test checks what a figure shows (its axes, labels and the data of its lines),
not just that a file was written."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure


@contextmanager
def saved_figures():
    """``{file name: Figure}`` of every figure saved inside the block."""
    saved: dict[str, Figure] = {}
    original = Figure.savefig

    def spy(self, fname, *args, **kwargs):
        saved[Path(str(fname)).name] = self
        return original(self, fname, *args, **kwargs)
    Figure.savefig = spy
    try:
        yield saved
    finally:
        Figure.savefig = original


def lines_of(fig: Figure, ylabel_part: str) -> list:
    """The lines of the axes whose y label contains ``ylabel_part`` (AssertionError naming the
    labels there are if none does)."""
    axes = [ax for ax in fig.axes if ylabel_part in ax.get_ylabel()]
    assert axes, f'no axes with "{ylabel_part}" in its y label: {[ax.get_ylabel() for ax in fig.axes]}'
    return [ln for ax in axes for ln in ax.get_lines()]


def has_series(fig: Figure, ylabel_part: str, x, y, atol: float = 1e-9) -> bool:
    """Whether some line of those axes draws exactly ``y`` against ``x``."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    for ln in lines_of(fig, ylabel_part):
        lx, ly = np.asarray(ln.get_xdata(), dtype=float), np.asarray(ln.get_ydata(), dtype=float)
        if lx.shape == x.shape and np.allclose(lx, x, atol=atol) and np.allclose(ly, y, atol=atol, equal_nan=True):
            return True
    return False
