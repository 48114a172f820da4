"""Failures and doubtful inputs of a scene run, said in the scene's own terms.

The fem layer reports what failed (a singular static system with the pieces that float, Newton
not converging, a boundary condition that holds no material); this module says which entries of
the scene file led to it and what to do: the ``[[boundary]]`` entries (``boundary[i]``) that hold
nothing, the ``[[cut]]`` entry that split a floating piece off, and the key to change
(``solver.free_pieces``, ``solver.load_steps``, ``solver.max_newton``, ``time.dt``). Every
message starts with the scene's source (the file name).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .specs import RegionSpec, SceneSpec

#: Pieces listed by name in a message before "and N more".
MAX_LISTED = 6


def split_off_by(history: Sequence[tuple[int, object, object]], emb) -> dict[int, int | None]:
    """For every piece of ``emb``: the index of the ``[[cut]]`` entry that split it off.

    ``history`` lists the applied cuts in order as ``(cut index, mesh before, mesh after)``,
    the last ``after`` being ``emb``. A piece was split off by the latest cut after which the
    piece of its material before that cut is more than one piece; None when no cut split it
    (a piece of the mesh as it was read).
    """
    pieces = np.asarray(emb.pieces)
    first = {int(p): int(k) for p, k in zip(*np.unique(pieces, return_index=True), strict=True)}
    out: dict[int, int | None] = {}
    for p, k in first.items():
        out[p] = None
        for index, before, after in reversed(history):
            origin = np.asarray(after.copy_origin)
            q = int(np.asarray(before.pieces)[origin[k]])
            siblings = np.unique(np.asarray(after.pieces)[np.asarray(before.pieces)[origin] == q])
            if len(siblings) > 1:
                out[p] = int(index)
                break
            k = int(origin[k])
    return out


def region_text(region: RegionSpec) -> str:
    """How a region is named in messages."""
    if region.side is not None:
        return f"side {region.side!r}"
    if region.box is not None:
        return f"box {list(region.box.min)} to {list(region.box.max)}"
    return f"plane through {list(region.plane.point)} with normal {list(region.plane.normal)}"


def material_bounds(emb) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box (lo, hi) of the material (not of the elements holding it)."""
    _, verts = emb.fragment_triangles() if emb.dim == 2 else emb.fragment_tets()
    flat = verts.reshape(-1, verts.shape[-1])
    return flat.min(axis=0), flat.max(axis=0)


def idle_boundary_text(spec: SceneSpec, index: int, emb, mesh_bounds) -> str:
    """``boundary[i]``: why it holds no material, and what to use instead."""
    region = spec.boundary[index].region
    text = (f"boundary[{index}].region: the {region_text(region)} holds no material (no copy "
            "whose material reaches the region has a node in it)")
    if region.side is not None:
        axis = "xyz".index(region.side[0])
        value = mesh_bounds[1 if region.side[1] == "+" else 0][axis]
        lo, hi = material_bounds(emb)
        text += (f"; a side is a side of the bounding box of the mesh's elements: "
                 f"{region.side[0]} = {value:g} here, while the material spans "
                 f"{region.side[0]} = {lo[axis]:g} to {hi[axis]:g}; use a box or plane region "
                 "on the material")
    return text


def idle_boundary_warnings(spec: SceneSpec, prob, mesh_bounds) -> list[str]:
    """One warning per ``[[boundary]]`` entry that holds no material."""
    return [f"{spec.source}: {idle_boundary_text(spec, i, prob.emb, mesh_bounds)}"
            for i in prob.idle_dirichlet()]


def _listed(pieces: Sequence[int]) -> str:
    shown = ", ".join(str(p) for p in pieces[:MAX_LISTED])
    more = len(pieces) - MAX_LISTED
    return shown + (f" and {more} more" if more > 0 else "")


def explain_singular(spec: SceneSpec, exc, prob, history, mesh_bounds) -> str:
    """The message of a singular static scene: which pieces float, which cut made them, which
    boundary entries hold nothing, and what to do."""
    held = prob.dirichlet_holdings()
    origins = split_off_by(history, prob.emb) if history else {}
    groups: dict[tuple, list[int]] = {}
    for p in exc.pieces:
        holders = tuple(i for i, h in enumerate(held) if p in h)
        groups.setdefault((origins.get(p), holders), []).append(p)
    parts = []
    for (cut, holders), pieces in groups.items():
        many = len(pieces) > 1
        modes = sorted({exc.free_modes.get(p, 6) for p in pieces})
        what = (f"piece{'s' if many else ''} {_listed(pieces)} ({'/'.join(map(str, modes))} "
                f"free rigid mode{'s' if max(modes) > 1 else ''}{' each' if many else ''})")
        if cut is not None:
            what += f", split off by cut[{cut}],"
        verb = "are" if many else "is"
        if holders:
            names = ", ".join(f"boundary[{i}]" for i in holders)
            what += (f" {verb} held only by {names}, which leaves {'them' if many else 'it'} "
                     "free to move")
        else:
            what += f" {verb} held by no [[boundary]] entry"
        parts.append(what)
    text = f"{spec.source}: static problem is singular: " + "; ".join(parts)
    for i in exc.idle_conditions:
        text += f"; {idle_boundary_text(spec, i, prob.emb, mesh_bounds)}"
    return (text + "; hold every piece (a [[boundary]] region on its material, or a spring to a "
            "held piece) or set solver.free_pieces = \"drop\" to leave the pieces without "
            "support out of the solve")


def explain_convergence(spec: SceneSpec, exc, dynamic: bool) -> str:
    """The message of a Newton failure, with the keys that help."""
    sv = spec.solver
    if dynamic:
        hint = (f"try a smaller time step (time.dt = {spec.time.dt:g}) or more Newton "
                f"iterations (solver.max_newton = {sv.max_newton})")
    else:
        hint = (f"try more load steps (solver.load_steps = {sv.load_steps}) or more Newton "
                f"iterations (solver.max_newton = {sv.max_newton})")
    return f"{spec.source}: {exc}; {hint}"


def explain_solver_failure(spec: SceneSpec, exc, dynamic: bool) -> str:
    """Any other solver failure, prefixed with the source and the part of the run."""
    part = "time stepping ([time])" if dynamic else "static solve ([solver])"
    text = f"{spec.source}: {part}: {exc}"
    if "load steps" in str(exc) and not dynamic:
        text += f" (solver.load_steps = {spec.solver.load_steps})"
    return text
