"""Coplanar triangles of a batch merged into convex polygons before insertion.

A blade, a planar incision or a square cutting plane arrives as many triangles on one plane,
each sharing edges with coplanar neighbours. Such shared edges bound nothing (the two triangles
cover both sides), so inserting the union of the triangles gives the same material cells as
inserting them one by one, for a fraction of the work: a strip of ten triangles becomes one
rectangle. Two polygons are merged across a shared edge only when the union stays convex,
decided exactly with :func:`planar.orient2d` in the plane's projection.
"""

from __future__ import annotations

from ..geometry.exact import plane_key, plane_through
from ..geometry.planar import orient2d, projection, to2d


def merge_coplanar(hp: list, tris, partners: list[tuple],
                   keys: list | None = None) -> list[tuple[list, list, int]]:
    """Convex polygons covering exactly the batch's triangles.

    Parameters
    ----------
    hp : list
        Exact homogeneous points of the soup.
    tris : array (n, 3)
        Triangles (point indices).
    partners : list of tuple
        Per triangle and edge, how the edge bounds coverage (:func:`soup.edge_partners`).
    keys : list, optional
        The triangles' plane keys, when already made (:func:`soup.triangle_keys`).

    Returns
    -------
    list of (ring, specs, source)
        Per polygon: point indices counter-clockwise in its plane's projection, the edge
        specification of each edge ``ring[k] -> ring[k + 1]`` (as in ``partners``), and the
        index of its first triangle. Triangles with no coplanar neighbour come back as they are.
    """
    keys = [None] * len(tris) if keys is None else keys
    polys = [_oriented(hp, tri, partners[s], s, keys[s]) for s, tri in enumerate(tris)]
    where = {}                              # directed "skip" edge (exact points) -> polygon
    for i, poly in enumerate(polys):
        _register(where, poly, i, hp)
    queue = [i for i, poly in enumerate(polys) if "skip" in poly["specs"]]
    while queue:
        i = queue.pop()
        poly = polys[i]
        if poly is None:
            continue
        for k, (u, v) in enumerate(_ring_edges(poly["ring"])):
            j = where.get((hp[v], hp[u]))
            if poly["specs"][k] != "skip" or j is None or j == i:
                continue
            other = polys[j]
            if other["key"] != poly["key"]:
                continue
            merged = _merged(poly, k, other, hp)
            if merged is None:
                continue
            _unregister(where, poly, hp)
            _unregister(where, other, hp)
            poly["ring"], poly["specs"] = merged
            polys[j] = None
            _register(where, poly, i, hp)
            queue.append(i)
            break
    return [(p["ring"], p["specs"], p["source"]) for p in polys if p is not None]


def _oriented(hp, tri, spec, source: int, key: tuple | None = None) -> dict:
    """A triangle as a polygon record, counter-clockwise in its plane's projection (``key``
    its plane key when already made)."""
    if key is None:
        key = plane_key(plane_through(*(hp[v] for v in tri)))
    ring, specs = [int(v) for v in tri], list(spec)
    if orient2d(*(to2d(hp[v], projection(key)) for v in ring)) < 0:
        ring, specs = [ring[0], ring[2], ring[1]], [specs[2], specs[1], specs[0]]
    return {"key": key, "ring": ring, "specs": specs, "source": source}


def _register(where: dict, poly: dict, i: int, hp) -> None:
    for k, (u, v) in enumerate(_ring_edges(poly["ring"])):
        if poly["specs"][k] == "skip":
            where[hp[u], hp[v]] = i


def _unregister(where: dict, poly: dict, hp) -> None:
    for k, (u, v) in enumerate(_ring_edges(poly["ring"])):
        if poly["specs"][k] == "skip":
            where.pop((hp[u], hp[v]), None)


def _ring_edges(ring: list[int]) -> list[tuple[int, int]]:
    return [(ring[k], ring[(k + 1) % len(ring)]) for k in range(len(ring))]


def _merged(a: dict, ka: int, b: dict, hp):
    """a's ring with its edge ``ka`` replaced by the rest of b's ring; None unless convex."""
    ra, sa, rb, sb = a["ring"], a["specs"], b["ring"], b["specs"]
    na, nb = len(ra), len(rb)
    kb = next(k for k, (u, v) in enumerate(_ring_edges(rb))
              if hp[u] == hp[ra[(ka + 1) % na]] and hp[v] == hp[ra[ka]])
    ring = [ra[(ka + 1 + i) % na] for i in range(na)]              # starts after the edge
    specs = [sa[(ka + 1 + i) % na] for i in range(na - 1)]         # a's edges up to ra[ka]
    ring += [rb[(kb + 2 + i) % nb] for i in range(nb - 2)]         # b's other vertices
    specs += [sb[(kb + 1 + i) % nb] for i in range(nb - 1)]
    if len({hp[v] for v in ring}) != len(ring):
        return None
    proj = projection(a["key"])
    pts = [to2d(hp[v], proj) for v in ring]
    turns = [orient2d(pts[k - 1], pts[k], pts[(k + 1) % len(pts)]) for k in range(len(pts))]
    if min(turns) < 0:
        return None
    # a corner on a straight run of two free edges bounds nothing: both edges lie on one plane
    keep = [k for k in range(len(ring))
            if not (turns[k] == 0 and specs[k - 1] is None and specs[k] is None)]
    return [ring[k] for k in keep], [specs[k] for k in keep]
