"""Generate the small surface and mesh files that the example scenes of docs/examples/ use.

Run from anywhere: ``python docs/examples/make_surfaces.py``. The outputs are committed, so the
examples do not need this script; it documents how they were made and regenerates them
identically (every random choice is seeded).

Files written next to this script:

* ``fig2_triangles.obj``: 50 random triangles through the unit tetrahedron, 11 large enough to
  cross it and 39 small ones that end inside it (paper, Fig. 2: "over a thousand pieces by fifty
  cutting triangles, many of which only partially intersect the tetrahedron");
* ``fig3_tet.vtu``: a single tetrahedron (paper, Fig. 3);
* ``fig4_planes.obj``: 32 planar squares, 16 normal to x and 16 normal to y (paper, Fig. 4);
* ``fig5_star_cups.obj``: six star-shaped cookie cutters, one pressed into each face of the unit
  cube to depth ``STAR_DEPTH`` (an extruded star outline closed at the bottom; paper, Fig. 5);
* ``fig8_tube.obj``: a closed tube (two cylinders and two annular caps) that carves a slinky's
  body out of a block, and ``fig8_helix_K.obj`` (K = 0..2): the helical ribbon that cuts the
  tube into a coil, in three consecutive parts applied at increasing times (paper, Fig. 8);
* ``fig10_head.obj``: a closed, outward-oriented ellipsoid (a subdivided icosahedron), carved
  into a BCC mesh; ``fig10_incision.obj``: a half-disc incision into it (paper, Fig. 10).
"""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from cutfem import merge_surfaces

HERE = Path(__file__).resolve().parent

#: Star of the cookie cutter: N_TIPS tips of radius STAR_R, notches of radius STAR_RI.
N_TIPS, STAR_R, STAR_RI, STAR_DEPTH = 5, 0.3, 0.14, 0.2


def write(name: str, points, triangles) -> None:
    m = meshio.Mesh(np.asarray(points, float), [("triangle", np.asarray(triangles, np.int64))])
    meshio.write(HERE / name, m)
    print(f"{name}: {len(triangles)} triangles")


def square(point, normal, half):
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.eye(3)[np.argmin(np.abs(n))]
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c = np.asarray(point, float)
    pts = [c + half * (su * u + sv * v) for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return np.array(pts), np.array([[0, 1, 2], [0, 2, 3]])


def merge(parts):
    return merge_surfaces(*parts)


#: fig2: triangles crossing the tetrahedron, triangles ending in it, and their sizes
FIG2 = dict(crossing=11, partial=39, spread=0.12, crossing_radius=2.0, partial_radius=(0.1, 0.3),
            seed=7)


def fig2():
    """Equilateral triangles in random planes through points near the tetrahedron's centroid:
    the first ``crossing`` with circumradius 2 (they cross the whole tetrahedron), the others
    small (they end inside it)."""
    f = FIG2
    rng = np.random.default_rng(f["seed"])
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    centre = tet.mean(axis=0)
    n = f["crossing"] + f["partial"]
    pts = []
    for i in range(n):
        c = centre + rng.uniform(-f["spread"], f["spread"], 3)
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        u = np.cross(normal, rng.normal(size=3))
        u /= np.linalg.norm(u)
        v = np.cross(normal, u)
        r = f["crossing_radius"] if i < f["crossing"] else rng.uniform(*f["partial_radius"])
        angles = rng.uniform(0, 2 * np.pi) + np.array([0, 2 * np.pi / 3, 4 * np.pi / 3])
        pts.extend(c + r * (np.cos(a) * u + np.sin(a) * v) for a in angles)
    write("fig2_triangles.obj", np.array(pts), np.arange(3 * n).reshape(n, 3))


def fig3():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    meshio.write(HERE / "fig3_tet.vtu", meshio.Mesh(pts, [("tetra", np.array([[0, 1, 2, 3]]))]))
    print("fig3_tet.vtu: 1 tetrahedron")


def fig4():
    xs = (np.arange(16) + 0.5) / 16 + 0.013
    parts = [square([x, 0.5, 0.5], [1, 0, 0], 2.0) for x in xs]
    parts += [square([0.5, y, 0.5], [0, 1, 0], 2.0) for y in xs - 0.027]
    write("fig4_planes.obj", *merge(parts))


def star_outline():
    k = np.arange(2 * N_TIPS)
    ang = np.pi * k / N_TIPS + np.pi / 2
    r = np.where(k % 2 == 0, STAR_R, STAR_RI)
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def star_area() -> float:
    """Area of the star polygon (used by tests/test_examples.py)."""
    return float(N_TIPS * STAR_R * STAR_RI * np.sin(np.pi / N_TIPS))


def cup(face_axis: int, sign: int):
    """Star cup pressed into the face x[face_axis] = (1 + sign) / 2 of the unit cube."""
    s2 = star_outline()
    m = len(s2)
    top, bottom = -0.1, STAR_DEPTH                  # depth measured inward from the face
    local = [np.column_stack([s2, np.full(m, top)]), np.column_stack([s2, np.full(m, bottom)]),
             np.array([[0.0, 0.0, bottom]])]
    loc = np.vstack(local)
    tris = []
    for i in range(m):
        j = (i + 1) % m
        tris += [[i, j, m + j], [i, m + j, m + i]]
        tris.append([m + i, m + j, 2 * m])
    # map (a, b, depth) to the cube: depth measured inward from the face
    other = [a for a in range(3) if a != face_axis]
    pts = np.empty_like(loc)
    pts[:, other[0]] = 0.5 + loc[:, 0]
    pts[:, other[1]] = 0.5 + loc[:, 1]
    face = (1 + sign) / 2
    pts[:, face_axis] = face - sign * loc[:, 2]
    return pts, np.array(tris)


def fig5():
    parts = [cup(axis, sign) for axis in range(3) for sign in (-1, 1)]
    write("fig5_star_cups.obj", *merge(parts))


def cylinder_ring(r_out, r_in, z0, z1, n, centre=(0.5, 0.5)):
    """Closed tube between radii r_in < r_out and heights z0 < z1, outward oriented."""
    ang = 2 * np.pi * np.arange(n) / n
    c = np.asarray(centre)
    ring = lambda r, z: np.column_stack([c[0] + r * np.cos(ang), c[1] + r * np.sin(ang),  # noqa: E731
                                         np.full(n, z)])
    pts = np.vstack([ring(r_out, z0), ring(r_out, z1), ring(r_in, z0), ring(r_in, z1)])
    O0, O1, I0, I1 = 0, n, 2 * n, 3 * n
    tris = []
    for i in range(n):
        j = (i + 1) % n
        tris += [[O0 + i, O0 + j, O1 + j], [O0 + i, O1 + j, O1 + i]]        # outer wall: out
        tris += [[I0 + i, I1 + j, I0 + j], [I0 + i, I1 + i, I1 + j]]        # inner wall: in
        tris += [[O1 + i, O1 + j, I1 + j], [O1 + i, I1 + j, I1 + i]]        # top cap: up
        tris += [[O0 + i, I0 + j, O0 + j], [O0 + i, I0 + i, I0 + j]]        # bottom cap: down
    return pts, np.array(tris)


#: slinky: tube radii, heights (the top cap on the block's top face z = 1, where the slinky is
#: held), the height the helix climbs to (below it a ring stays whole), helix pitch, segments
#: per turn and the parts the helix is cut in
SLINKY = dict(r_out=0.42, r_in=0.22, z0=0.08, z1=1.0, z_helix=0.83, n=16, pitch=0.21, parts=3)


def helix_part(k: int):
    s = SLINKY
    turns = (s["z_helix"] - s["z0"]) / s["pitch"]
    per = s["n"]
    total = int(round(turns * per))
    lo, hi = k * total // s["parts"], (k + 1) * total // s["parts"]
    th = 2 * np.pi * np.arange(lo, hi + 1) / per
    z = s["z0"] + s["pitch"] * th / (2 * np.pi)
    r_a, r_b = s["r_in"] - 0.05, s["r_out"] + 0.05
    inner = np.column_stack([0.5 + r_a * np.cos(th), 0.5 + r_a * np.sin(th), z])
    outer = np.column_stack([0.5 + r_b * np.cos(th), 0.5 + r_b * np.sin(th), z])
    m = len(th)
    pts = np.vstack([inner, outer])
    tris = []
    for i in range(m - 1):
        tris += [[i, i + 1, m + i + 1], [i, m + i + 1, m + i]]
    return pts, np.array(tris)


def fig8():
    s = SLINKY
    write("fig8_tube.obj", *cylinder_ring(s["r_out"], s["r_in"], s["z0"], s["z1"], s["n"]))
    for k in range(s["parts"]):
        write(f"fig8_helix_{k}.obj", *helix_part(k))


def icosphere(level: int):
    t = (1 + 5**0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
         [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    v = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(level):
        cache, nf = {}, []

        def mid(a, b, v=v, cache=cache):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = v[a] + v[b]
                v.append(m / np.linalg.norm(m))
                cache[key] = len(v) - 1
            return cache[key]

        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = nf
    return np.array(v), np.array(f)


#: fig10: ellipsoid centre and semi-axes, inside the BCC box [0, 1]^3
HEAD = dict(centre=(0.5, 0.5, 0.5), axes=(0.33, 0.38, 0.42))


def fig10():
    v, f = icosphere(2)
    pts = np.asarray(HEAD["centre"]) + v * np.asarray(HEAD["axes"])
    write("fig10_head.obj", pts, f)
    # the incision: a half-disc in the plane y = 0.503, entering from x+ to x = 0.35
    n = 12
    ang = np.linspace(-np.pi / 2, np.pi / 2, n + 1)
    rim = np.column_stack([0.95 - 0.6 * np.cos(ang), np.full(n + 1, 0.503),
                           0.5 + 0.3 * np.sin(ang)])
    centre = np.array([[0.95, 0.503, 0.5]])
    pts = np.vstack([centre, rim])
    tris = [[0, i + 1, i + 2] for i in range(n)]
    write("fig10_incision.obj", pts, np.array(tris))


if __name__ == "__main__":
    fig2()
    fig3()
    fig4()
    fig5()
    fig8()
    fig10()
