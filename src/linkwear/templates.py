"""Starting points for a new mechanism description (``linkwear new-mechanism``): commented template files.

The ``fourbar_leg`` template (the default) is the worked example of ``docs/mechanism-format.md`` and
``examples/fourbar_leg.toml`` (a test keeps the three identical). Every other template is a copy of a built-in
description, by its name (``jansen``, ``fourbar``, ...); the built-in ``fourbar`` is a different four-bar from the
worked example, which is why the worked example's template has its own name.
Templates live here, not in ``linkwear/mechanisms/``, because every ``*.toml`` file there is a built-in.
"""

from __future__ import annotations

from importlib import resources

from .mechanism import builtin_names

DEFAULT_TEMPLATE = "fourbar_leg"

FOURBAR = r"""# A crank-rocker four-bar leg with a coupler-triangle foot: a small, complete linkwear description.
# Format reference: docs/mechanism-format.md (in the linkwear repository). Try it:
#   linkwear evaluate fourbar_leg.toml
#   linkwear draw fourbar_leg.toml --all-modes --out modes.png
#
#   B                    B: the rocker pivot (ground)
#    \ rocker
#     C-----O-----A      C-A: the coupler; the crank O-A turns about O (drawn at crank angle 0)
#      \         /
#       \       /        A-C-F: the coupler triangle, one rigid body
#        \     /
#         \   /
#          \ /
#           F            F: the foot
name = "fourbar_leg"
title = "Four-bar leg (crank-rocker with a coupler-triangle foot)"
source = "linkwear worked example; lengths from a small search for a flat stance, rounded to whole mm"
default_assembly = "open"
stance_fraction = 0.15    # stance: the foot is in the lowest 15 % of its height range

# Every length in mm. These names are what --set NAME=MM changes and what the expressions below use.
[lengths_mm]
crank = 15.0      # O-A
coupler = 28.0    # A-C
rocker = 34.0     # B-C
pivot_x = 25.0    # the rocker pivot B sits pivot_x to the left of O ...
pivot_y = 33.0    # ... and pivot_y above it
foot_a = 57.0     # A-F, a side of the foot triangle
foot_c = 56.0     # C-F, the other side

# Fixed points [x, y] in mm: numbers or expressions over the lengths.
[ground]
O = [0.0, 0.0]
B = ["-pivot_x", "pivot_y"]

# The crank: tip A = O + crank (cos θ, sin θ), θ counter-clockwise from +x.
[crank]
center = "O"
tip = "A"
length = "crank"
direction = "ccw"
phase_deg = 0.0

# Construction steps, in order; each places one new point from two points already placed.
[[steps]]
point = "C"          # |C - A| = coupler and |C - B| = rocker: a circle intersection
kind = "circle"
from = ["A", "B"]
radii = ["coupler", "rocker"]

[[steps]]
point = "F"          # the foot: |F - A| = foot_a, |F - C| = foot_c
kind = "circle"
from = ["A", "C"]
radii = ["foot_a", "foot_c"]

# Moving bodies, each made of uniform slender bars between points (mass = line density x total bar length).
[[bodies]]
name = "crank"
bars = [["O", "A"]]

[[bodies]]
name = "coupler"     # a rigid triangle: three bars
bars = [["A", "C"], ["C", "F"], ["A", "F"]]

[[bodies]]
name = "rocker"
bars = [["B", "C"]]

# Pins: each joins two bodies (or a body and the ground) at one point.
# Grübler: 3 x 3 bodies - 2 x 4 pins = 1 degree of freedom.
[[pins]]
name = "O (crank-ground)"
point = "O"
bodies = ["crank", "ground"]

[[pins]]
name = "A (crank-coupler)"
point = "A"
bodies = ["crank", "coupler"]

[[pins]]
name = "C (coupler-rocker)"
point = "C"
bodies = ["coupler", "rocker"]

[[pins]]
name = "B (rocker-ground)"
point = "B"
bodies = ["rocker", "ground"]

[foot]
point = "F"
body = "coupler"

# Assembly modes: the branch sign of every circle step. Sign s picks the intersection X with
# (P2 - P1) x (X - P1) of sign s, where P1, P2 are the step's 'from' points.
[assembly.open]
description = "the leg: the foot hangs below the frame and walks on a flat stance"
branches = { C = 1, F = 1 }

[assembly.crossed]
description = "the other branch of the four-bar loop: the coupler crosses over; not a useful leg"
branches = { C = -1, F = 1 }
"""
"""A crank-rocker four-bar leg with a coupler-triangle foot, fully commented (mechanism name ``fourbar_leg``)."""


def template_names() -> list:
    """Names of the templates: ``fourbar_leg`` (the worked example, the default), then every built-in."""
    return [DEFAULT_TEMPLATE] + [name for name in builtin_names() if name != DEFAULT_TEMPLATE]


def template_text(kind: str) -> str:
    """The text of template ``kind`` (one of :func:`template_names`)."""
    if kind == DEFAULT_TEMPLATE:
        return FOURBAR
    if kind in builtin_names():
        return (resources.files("linkwear.mechanisms") / f"{kind}.toml").read_text(encoding="utf-8")
    raise ValueError(f"unknown template {kind!r}; templates are {', '.join(template_names())}")
