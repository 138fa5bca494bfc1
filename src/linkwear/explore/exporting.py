"""The explorer's Export button: one fabrication file of the current design, in memory (never a path)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InvalidInputError

MIME = {"dxf": "application/dxf", "svg": "image/svg+xml", "csv": "text/csv"}
"""The media type of each exported file's extension."""


def export_file(export, subject, design, fmt: str) -> tuple:
    """``(file name, bytes, media type)`` of ``design``'s ``fmt`` file (``dxf``, ``svg`` or ``csv``, the parts list).

    ``export`` is :func:`linkwear.report.parts_files.export_bytes`. A walker exports the whole machine, every
    leg with the design's lengths.
    """
    if fmt not in MIME:
        raise InvalidInputError(f"export: {fmt!r} is not one of {', '.join(MIME)}.")
    lengths = np.array(design.lengths_mm) * 1e-3
    formats = ("svg", "dxf") if fmt == "csv" else (fmt,)
    if subject.walker is None:
        files = export(subject.mechanism, lengths, design.assembly, formats=formats)
    else:
        legs = tuple(dataclasses.replace(leg, lengths=lengths.copy()) for leg in subject.walker.legs)
        files = export(dataclasses.replace(subject.walker, legs=legs), None, None, formats=formats)
    for name, data in files.items():
        if name.lower().endswith("." + fmt):
            return name, bytes(data), MIME[fmt]
    raise InvalidInputError(f"export: no .{fmt} file was made (got {', '.join(files)}).")
