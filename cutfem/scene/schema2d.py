"""The two-dimensional parts of the scene schema (:mod:`cutfem.scene.schema`): the ``[planar]``
section, inline polylines and segment soups as cuts, the closedness of a 2D carve, and the box
mesh's defaults by its dimension (two sizes make a rectangle of triangles).
"""

from __future__ import annotations

import numpy as np

from ..box_meshes import PATTERNS, PATTERNS_2D
from ..cutting.segments import check_closed_polyline
from ..errors import SurfaceError
from ..fem.planar import MODELS as PLANAR_MODELS
from .specs import PlanarSpec, PolylineSpec, SegmentsSpec
from .validator import (
    Boolean,
    Context,
    Integer,
    Key,
    List,
    Number,
    String,
    Table,
    check_indices,
    join_path,
    vector,
)


def finish_box_mesh(v: dict, path: str, ctx: Context) -> dict:
    """Sizes, cells and origin of one dimension; the pattern's default is the dimension's."""
    dim = len(v["size"])
    if any(s <= 0 for s in v["size"]):
        ctx.error(join_path(path, "size"), f"expected {dim} positive numbers, got "
                  f"{list(v['size'])}")
    if len(v["cells"]) != dim:
        ctx.error(join_path(path, "cells"), f"expected {dim} integers (one per size), got "
                  f"{len(v['cells'])}")
    patterns = PATTERNS_2D if dim == 2 else PATTERNS
    if v["pattern"] is None:
        v["pattern"] = patterns[0] if dim == 2 else "6tet"
    elif v["pattern"] not in patterns:
        ctx.error(join_path(path, "pattern"), f"a {dim}D box takes one of {list(patterns)}, got "
                  f"{v['pattern']!r}")
    if v["origin"] is None:
        v["origin"] = (0.0,) * dim
    elif len(v["origin"]) != dim:
        ctx.error(join_path(path, "origin"), f"expected {dim} numbers, got {len(v['origin'])}")
    return v


def finish_segments(v: dict, path: str, ctx: Context) -> dict:
    """Segment indices in range and distinct."""
    return check_indices(v, "segments", path, ctx)


def check_planar_carve(v: dict, path: str, ctx: Context) -> None:
    """A 2D carve is a closed polyline: ``polyline.closed``, or segments forming closed loops
    (:func:`cutfem.cutting.segments.check_closed_polyline`)."""
    if v["polyline"] is not None and not v["polyline"].closed:
        ctx.error(path, "carve needs a closed polyline (polyline.closed = true)")
    elif v["segments"] is not None:
        seg = v["segments"]
        try:
            check_closed_polyline(np.asarray(seg.points, float),
                                  np.asarray(seg.segments, np.int64), where="the segments")
        except SurfaceError as exc:
            ctx.error(path, str(exc))


POLYLINE = Key(Table({
    "points": Key(List(vector(), min_length=2, noun="points [x, y]"), required=True,
                  doc="the polyline's points, joined in order"),
    "closed": Key(Boolean(), default=False, doc="join the last point to the first"),
}, cls=PolylineSpec), doc="a 2D polyline given inline")

SEGMENTS = Key(Table({
    "points": Key(List(vector(), min_length=2, noun="points [x, y]"), required=True,
                  doc="vertex coordinates"),
    "segments": Key(List(List(Integer(min=0), length=2, noun="indices"), min_length=1,
                         noun="segments [i, j]"), required=True,
                    doc="vertex indices (from 0) of each segment"),
}, cls=SegmentsSpec, finish=finish_segments), doc="a 2D segment soup given inline")

PLANAR = Table({
    "model": Key(String(PLANAR_MODELS), default="plane-stress",
                 doc="plane-stress, plane-strain (two displacement components) or membrane "
                 "(three: the sheet moves in space)"),
    "thickness": Key(Number(min=0.0, min_open=True), default=1.0,
                     doc="thickness of the plate or sheet"),
    "bending": Key(Number(min=0.0), doc="bending stiffness D of a membrane (moment per unit "
                   "length per unit curvature; a plate's is E t^3 / (12 (1 - nu^2))); none: "
                   "no bending (cutfem.fem.bending)"),
}, cls=PlanarSpec)
