"""Making and saving figures: matplotlib's object API only, so any backend works and no window ever opens.

Every figure of linkwear is a :class:`matplotlib.figure.Figure` made here (never through pyplot, which would
pick and start a backend), and every figure is written by :func:`save_figure`. The backend is the caller's: the
``linkwear`` command selects Agg (:func:`linkwear.cli.main`); a library user keeps theirs.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

from matplotlib.figure import Figure

from .. import validate
from ..files import write_bytes

DPI = 150
"""The default resolution of a saved figure [dpi]."""

_REPRODUCIBLE = {"png": {"Software": None}, "pdf": {"CreationDate": None}, "svg": {"Date": None}}
"""Metadata left out so that the same figure gives the same bytes (no timestamp, no version string)."""


def new_figure(figsize=None, **options) -> Figure:
    """A figure of ``figsize`` inches (matplotlib's default when None), not managed by pyplot.

    ``options`` go to :class:`matplotlib.figure.Figure` (e.g. ``layout="constrained"``).
    """
    return Figure(figsize=figsize, **options)


def axes(ax=None, figsize=None, **options):
    """``ax``, or the one axes of a new figure (:func:`new_figure`) when ``ax`` is None."""
    return ax if ax is not None else new_figure(figsize, **options).add_subplot()


def save_figure(fig, path, *, dpi: int = DPI, formats=None, min_dpi: int = 1, bbox_inches=None) -> list:
    """Save ``fig`` atomically, then close it; returns the paths written.

    Parameters
    ----------
    fig : matplotlib Figure, or an Axes (its figure is saved)
    path : str or Path, the file (its suffix names the format: ``.png``, ``.pdf``, ``.svg``, ...) or, with
        ``formats``, the stem to which each format's suffix is appended
    dpi : int >= ``min_dpi``, the resolution [dpi]
    formats : sequence of str or None, e.g. ``("png", "pdf")``: one file per format
    min_dpi : int, the lowest resolution the caller allows (the paper's recipe: 100, below which labels blur)
    bbox_inches : passed to :meth:`~matplotlib.figure.Figure.savefig` (``"tight"`` trims the margins)

    Each file is written through :func:`linkwear.files.write_bytes` (a reader sees the old file or the whole
    new one), without the metadata that would differ between runs. Closing releases the figure from pyplot
    when pyplot manages it (a figure of the caller's ``plt.subplots``); pyplot is never imported here.
    """
    validate.integer("dpi", dpi, low=min_dpi, kind="argument")
    fig = fig if isinstance(fig, Figure) else fig.figure
    paths = [Path(path)] if formats is None else [Path(f"{path}.{ext}") for ext in formats]
    for target in paths:
        ext = target.suffix.lstrip(".").lower() or "png"
        buffer = io.BytesIO()
        fig.savefig(buffer, format=ext, dpi=dpi, metadata=_REPRODUCIBLE.get(ext), bbox_inches=bbox_inches)
        write_bytes(target, buffer.getvalue())
    close(fig)
    return paths


def close(fig):
    """Release a figure: from pyplot if pyplot manages it (pyplot is not imported for this)."""
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:
        pyplot.close(fig)


__all__ = ["DPI", "axes", "close", "new_figure", "save_figure"]
