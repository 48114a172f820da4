"""The exact affine map from a tetrahedron's current (float) corners to its rest corners, in
integers.

Every float is a dyadic rational, so after one common power-of-two scale the corners of both
tetrahedra are integers; the map is then ``y = r0 + R adj(D) (x - c0) / det(D)`` with integer
matrices ``D`` (current edges), ``R`` (rest edges) and the adjugate of ``D``, and the image of a
float point is an integer homogeneous point, made canonical by one gcd. The same exact rational
point as the map in fractions (:func:`cutfem.cutting.distribution.world_to_rest`), hence the
same canonical tuple, without a fraction (and its gcd) per operation.
"""

from __future__ import annotations

from collections.abc import Callable

from ..geometry.exact import canonical


def _scaled(coords: list[list[float]]) -> tuple[list[list[int]], int]:
    """Integer coordinates ``coords * 2^e`` and ``2^e``, the least power that makes all of
    them integers."""
    ratios = [[float(v).as_integer_ratio() for v in p] for p in coords]
    s = max(d for p in ratios for _, d in p)
    return [[n * (s // d) for n, d in p] for p in ratios], s


def integer_affine_map(rest: list[list[float]], current: list[list[float]]
                       ) -> Callable[[list[float]], tuple[int, int, int, int]] | None:
    """The exact map from tetrahedron ``current`` (4 float corners) to ``rest`` (4 float
    corners), as a function of a float point giving its canonical homogeneous image; None when
    ``current`` is flat (no map exists)."""
    (C, sc), (R, sr) = _scaled(current), _scaled(rest)
    D = [[C[j + 1][i] - C[0][i] for j in range(3)] for i in range(3)]
    E = [[R[j + 1][i] - R[0][i] for j in range(3)] for i in range(3)]
    adj = [[D[(j + 1) % 3][(i + 1) % 3] * D[(j + 2) % 3][(i + 2) % 3]
            - D[(j + 1) % 3][(i + 2) % 3] * D[(j + 2) % 3][(i + 1) % 3] for j in range(3)]
           for i in range(3)]
    det = sum(D[0][k] * adj[k][0] for k in range(3))
    if det == 0:
        return None
    if det < 0:                         # the homogeneous weight below comes out positive
        det, adj = -det, [[-v for v in row] for row in adj]
    # y = R0 / sr + (E / sr) adj (x - C0 / sc) / (det / sc): with x = a / w,
    # y = (R0 det w + E adj (a sc - C0 w)) / (sr det w)
    N = [[sum(E[i][k] * adj[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    r0, c0 = R[0], C[0]

    seen: dict = {}                     # a cut maps each soup point many times per copy

    def apply(p) -> tuple[int, int, int, int]:
        key = tuple(float(v) for v in p)
        got = seen.get(key)
        if got is None:
            got = seen[key] = _image(key)
        return got

    def _image(p) -> tuple[int, int, int, int]:
        ratios = [v.as_integer_ratio() for v in p]
        w = max(d for _, d in ratios)
        q = [n * (w // d) * sc - c * w for (n, d), c in zip(ratios, c0, strict=True)]
        dw = det * w
        return canonical(tuple(r0[i] * dw + N[i][0] * q[0] + N[i][1] * q[1] + N[i][2] * q[2]
                               for i in range(3)) + (sr * dw,))

    return apply
