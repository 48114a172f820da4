"""Dimensions of a scene: a 2D (triangle) scene's points have two coordinates and its vectors
the model's components (two in the plane, three for a membrane); a 3D scene's have three.

The scene's ``[planar]`` section makes it 2D. :func:`check_dimensions` is the cross check of
:mod:`cutfem.scene.schema` (it also fills the boundary defaults, which depend on the number of
components).
"""

from __future__ import annotations

import dataclasses

from .validator import Context


def scene_dimensions(v) -> tuple[int, int]:
    """``(dim, components)`` of a scene: a ``[planar]`` section makes it 2D (two components,
    three for a membrane)."""
    planar = v["planar"] if isinstance(v, dict) else v.planar
    if planar is None:
        return 3, 3
    return 2, (3 if planar.model == "membrane" else 2)


def _need(ctx: Context, value, n: int, key: str, what: str) -> None:
    if value is not None and len(value) != n:
        ctx.error(key, f"expected {n} numbers, got {len(value)} ({what} of a {n}-component "
                  "scene)" if what == "a vector" else f"expected {n} numbers, got {len(value)}")


def _check_region(ctx: Context, r, dim: int, key: str) -> None:
    if r.box is not None:
        _need(ctx, r.box.min, dim, f"{key}.box.min", "a point")
        _need(ctx, r.box.max, dim, f"{key}.box.max", "a point")
    if r.plane is not None:
        _need(ctx, r.plane.point, dim, f"{key}.plane.point", "a point")
        _need(ctx, r.plane.normal, dim, f"{key}.plane.normal", "a direction")
    if dim == 2 and r.side is not None and r.side[0] == "z":
        ctx.error(f"{key}.side", f"a 2D mesh has no side {r.side!r}")


def check_dimensions(v: dict, ctx: Context) -> None:
    """Points have the mesh's dimension, vectors the model's components; defaults filled."""
    dim, comps = scene_dimensions(v)
    planar = v["planar"]
    if planar is not None and planar.bending is not None and (
            planar.model != "membrane" or v["discretization"].order != 1):
        ctx.error("planar.bending", "bending is a term of P1 membranes (model = \"membrane\", "
                  "discretization.order = 1)")
    box = v["mesh"].box
    if box is not None and len(box.size) != dim:
        need = "no [planar] section" if dim == 2 else "a [planar] section (the 2D model)"
        ctx.error("mesh.box.size", f"a {len(box.size)}D box needs {need}")
        return
    names = ("x", "y", "z")[:comps]
    bounds = []
    for i, bc in enumerate(v["boundary"]):
        key = f"boundary[{i}]"
        _check_region(ctx, bc.region, dim, f"{key}.region")
        _need(ctx, bc.displacement, comps, f"{key}.displacement", "a displacement")
        bad = [c for c in (bc.components or ()) if c not in names]
        if bad:
            ctx.error(f"{key}.components", f"a {comps}-component model has no component "
                      f"{bad[0]!r}")
        bounds.append(dataclasses.replace(
            bc, displacement=bc.displacement or (0.0,) * comps,
            components=bc.components or names))
    v["boundary"] = tuple(bounds)
    for i, load in enumerate(v["load"]):
        key = f"load[{i}]"
        for name in ("acceleration", "traction", "force"):
            _need(ctx, getattr(load, name, None), comps, f"{key}.{name}", "a vector")
        for name in ("point", "a", "b"):
            _need(ctx, getattr(load, name, None), dim, f"{key}.{name}", "a point")
        if getattr(load, "region", None) is not None:
            _check_region(ctx, load.region, dim, f"{key}.region")
    for i, p in enumerate(v["probe"]):
        _need(ctx, p.point, dim, f"probe[{i}].point", "a point")
    for i, c in enumerate(v["cut"]):
        key = f"cut[{i}]"
        if dim == 3 and (c.polyline is not None or c.segments is not None):
            ctx.error(key, "polyline and segments cut 2D meshes (a 3D scene cuts with "
                      "surface, plane or triangles)")
        if dim == 2 and (c.plane is not None or c.triangles is not None):
            ctx.error(key, "a 2D mesh is cut by a polyline, segments or a line file")
        inline = c.polyline if c.polyline is not None else c.segments
        for j, pt in enumerate(inline.points if inline is not None else ()):
            _need(ctx, pt, 2, f"{key}.points[{j}]", "a 2D point")
