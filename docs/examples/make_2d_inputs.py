"""Generate the polyline files that the 2D example scenes of docs/examples/ use.

Run from anywhere: ``python docs/examples/make_2d_inputs.py``. The outputs are committed, so the
examples do not need this script; it documents how they were made and regenerates them
identically. Files written next to this script (line cells, points at z = 0):

* ``fig1_spiral.vtu``: the paper's Fig. 1 spiral, 17 turns from radius 0.02 to 0.47 around the
  centre of a unit sheet (:func:`cutfem.examples.fig1_spiral`);
* ``perforated_plate_outline.vtu``: a closed outline that carves a 200 x 100 mm plate with
  three round holes of radius 15 mm (48-gons) out of a larger box mesh: the outer rectangle
  counter-clockwise, the holes clockwise.
"""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from cutfem.cutting.segments import polyline
from cutfem.examples import fig1_spiral

HERE = Path(__file__).resolve().parent


def write_lines(name: str, points, segments) -> None:
    p = np.column_stack([np.asarray(points, float), np.zeros(len(points))])
    meshio.write(HERE / name, meshio.Mesh(p, [("line", np.asarray(segments, np.int64))]))
    print(f"{name}: {len(segments)} segments")


def perforated_plate_outline():
    """Outer rectangle [0, 200] x [0, 100] (ccw) and three holes (cw), as one closed soup."""
    outer = np.array([[0.0, 0.0], [200.0, 0.0], [200.0, 100.0], [0.0, 100.0]])
    parts = [polyline(outer, closed=True)]
    t = 2 * np.pi * np.arange(48) / 48
    for cx in (50.0, 100.0, 150.0):
        ring = np.column_stack([cx + 15.0 * np.cos(t), 50.0 - 15.0 * np.sin(t)])  # clockwise
        parts.append(polyline(ring, closed=True))
    pts, segs, n = [], [], 0
    for p, s in parts:
        pts.append(p)
        segs.append(s + n)
        n += len(p)
    return np.vstack(pts), np.vstack(segs)


def main() -> None:
    _, (pts, segs) = fig1_spiral()
    write_lines("fig1_spiral.vtu", pts, segs)
    write_lines("perforated_plate_outline.vtu", *perforated_plate_outline())


if __name__ == "__main__":
    main()
