"""The ``[[blade]]`` and ``[fracture]`` sections of the scene schema (:mod:`cutfem.scene.schema`
holds the rest).

The checks are the library's own: a blade section is accepted when
:class:`cutfem.cutting.blade.Blade` accepts it, a fracture section when
:class:`cutfem.fem.fracture.Fracture` does (one source of truth); the criteria and directions
come from :mod:`cutfem.fem.fracture`. Also the check of a box's corners, which the regions of
:mod:`cutfem.scene.schema` share.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..cutting.blade import STITCH, Blade
from ..errors import CutfemError
from ..fem.fracture import CRITERIA, DIRECTIONS, Fracture
from .specs import BladeSpec, BoxRegionSpec, FractureSpec, InitialCrackSpec
from .validator import (
    INVALID,
    Boolean,
    Context,
    Integer,
    Key,
    List,
    Number,
    String,
    Table,
    Tables,
    Type,
    vec3,
)

__all__ = ["BLADE", "FRACTURE", "INITIAL_CRACK", "POSITIVE", "finish_box_region"]

#: A number > 0.
POSITIVE = Number(min=0.0, min_open=True)


def finish_box_region(v: dict, path: str, ctx: Context) -> dict:
    """A box region or box: ``min <= max`` in every component."""
    if any(a > b for a, b in zip(v["min"], v["max"], strict=True)):
        ctx.error(path, f"expected min <= max in every component, got min = {list(v['min'])}, "
                  f"max = {list(v['max'])}")
    return v


def _finish_blade(v: dict, path: str, ctx: Context) -> dict:
    if v["path"] is not None and (v["edge"] is not None or v["velocity"] is not None):
        return ctx.error(path, "give either path (keyframes) or edge with velocity, not both")
    if v["path"] is None and (v["edge"] is None or v["velocity"] is None):
        return ctx.error(path, "missing motion: give path (keyframes), or edge and velocity")
    if v["path"] is not None and (v["start"] != 0.0 or v["stop"] is not None):
        return ctx.error(path, "start and stop apply to a constant velocity, not to a path")
    try:                                          # the blade's own checks (one source of truth)
        Blade(edge=v["edge"], velocity=v["velocity"], path=v["path"], start=v["start"],
              stop=v["stop"], stitch=v["stitch"], name=path)
    except CutfemError as exc:
        return ctx.error(path, str(exc).removeprefix(f"{path}: "))
    return v


def _finish_fracture(v: dict, path: str, ctx: Context) -> dict:
    try:
        Fracture(strength=v["strength"], criterion=v["criterion"], toughness=v["toughness"],
                 max_cracks_per_step=v["max_cracks_per_step"],
                 max_initiations_per_step=v["max_initiations_per_step"],
                 direction=v["direction"])
    except CutfemError as exc:
        return ctx.error(path, str(exc).removeprefix("fracture: "))
    return v

@dataclass(frozen=True)
class _Keyframe(Type):
    """``[t, [[x, y, z], ...]]``: a time and the blade edge's points then."""

    name = "keyframe [t, [[x, y, z], ...]]"

    def check(self, value, path, ctx):
        if not isinstance(value, list | tuple) or len(value) != 2:
            return ctx.error(path, "expected a keyframe [t, [[x, y, z], ...]] (a time and the "
                             "edge's points)")
        t = Number(min=0.0).check(value[0], f"{path}[0]", ctx)
        pts = List(vec3(), min_length=2, noun="points [x, y, z]").check(value[1],
                                                                        f"{path}[1]", ctx)
        return INVALID if t is INVALID or pts is INVALID else (t, pts)


BLADE = Table({
    "edge": Key(List(vec3(), min_length=2, noun="points [x, y, z]"),
                doc="the cutting edge at time start: two points, or a polyline"),
    "velocity": Key(vec3(), doc="constant velocity of the edge (with edge)"),
    "path": Key(List(_Keyframe(), min_length=1, noun="keyframes"),
                doc="keyframes [t, points]: the edge's points at increasing times"),
    "start": Key(Number(min=0.0), default=0.0, doc="when a constant-velocity blade starts"),
    "stop": Key(Number(min=0.0), doc="when it stops (default: never)"),
    "stitch": Key(Number(min=0.0, min_open=True, max=1.0), default=STITCH,
                  doc="width of the stitch joining the strips on a moving body, as a fraction "
                      "of the element size"),
    "check": Key(Boolean(), default=False,
                 doc="check the exact invariants of the mesh after every step this blade cut"),
}, cls=BladeSpec, finish=_finish_blade)

INITIAL_CRACK = Table({
    "point": Key(vec3(), required=True, doc="a point of the crack plane"),
    "normal": Key(vec3(nonzero=True), required=True, doc="the crack plane's normal"),
    "box": Key(Table({
        "min": Key(vec3(), required=True, doc="lower corner"),
        "max": Key(vec3(), required=True, doc="upper corner"),
    }, cls=BoxRegionSpec, finish=finish_box_region),
        doc="crack only the tetrahedra whose centroid lies in this box (default: all the plane "
            "crosses)"),
}, cls=InitialCrackSpec)

FRACTURE = Table({
    "criterion": Key(String(CRITERIA), default="max-principal-stress",
                     doc="when a tetrahedron cracks"),
    "strength": Key(POSITIVE, doc="largest principal stress at which it cracks"),
    "toughness": Key(POSITIVE, doc="critical energy release rate (energy per crack area)"),
    "max_cracks_per_step": Key(Integer(min=1), default=16,
                               doc="tetrahedra that may crack per evaluation"),
    "max_initiations_per_step": Key(Integer(min=0), default=1,
                                    doc="new cracks that may start per evaluation"),
    "direction": Key(String(DIRECTIONS), default="principal",
                     doc="orientation of a growing crack"),
    "max_rounds": Key(Integer(min=1), default=100,
                      doc="static runs: evaluations (each followed by a re-solve) per load step"),
    "initial": Key(Tables(INITIAL_CRACK), default=(), doc="cracks seeded before the run"),
    "check": Key(Boolean(), default=False,
                 doc="check the exact invariants of the mesh after the seeding and every "
                     "fracture step"),
}, cls=FractureSpec, finish=_finish_fracture)
