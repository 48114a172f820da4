"""Saving and loading the whole cutting state, exactly (gzip-compressed JSON).

The file holds the original mesh and, for every cut tetrahedron, its exact convex pieces
(integer homogeneous vertices, planes, facet sides and coverage) and cells, so a long sequence of
cuts can be resumed: loading and cutting again gives the same result as never having saved.
JSON integers are unbounded, so nothing is rounded. Nothing in the file is executed. A 2D mesh
(``"dim": 2``; files without the key are 3D) holds triangles, and per cut triangle its convex
polygons: vertices ``(X, Y, W)`` in counter-clockwise order, the line of every edge, and every
edge's side and coverage.
"""

from __future__ import annotations

import gzip
import json
import os

import numpy as np

from ..errors import CutfemError
from ..geometry.polygon import ConvexPolygon
from ..geometry.polyhedron import ConvexPiece, Facet
from ..io.atomic import write_bytes
from ..mesh_input import make_tet_mesh, make_tri_mesh
from .cells import TetCells
from .cells2d import TriCells
from .rest_topology import RestTopology
from .topology2d import RestTopology2D

FORMAT = "cutfem-state"
VERSION = 1


def _encode_state(st: TetCells | TriCells) -> dict:
    planes, index = [], {}

    def pid(key):
        if key not in index:
            index[key] = len(planes)
            planes.append(list(key))
        return index[key]

    pieces = []
    for pc in st.pieces:
        if isinstance(pc, ConvexPolygon):
            pieces.append({"verts": [list(v) for v in pc.verts],
                           "lines": [pid(k) for k in pc.lines],
                           "sides": [[f.side, int(f.covered)] for f in pc.sides]})
            continue
        pieces.append({"verts": [list(v) for v in pc.verts],
                       "vplanes": [sorted(pid(k) for k in ps) for ps in pc.vplanes],
                       "facets": [[pid(k), f.side, int(f.covered)] for k, f in pc.facets.items()]})
    return {"planes": planes, "pieces": pieces, "piece_cell": list(st.piece_cell),
            "cell_material": [bool(m) for m in st.cell_material],
            "cell_origin": list(st.cell_origin)}


def _decode_polygons(d: dict) -> TriCells:
    lines = [tuple(int(v) for v in p) for p in d["planes"]]
    pieces = tuple(ConvexPolygon(tuple(tuple(int(x) for x in v) for v in pd["verts"]),
                                 tuple(lines[i] for i in pd["lines"]),
                                 tuple(Facet(int(side), bool(cov)) for side, cov in pd["sides"]))
                   for pd in d["pieces"])
    return TriCells(pieces, tuple(int(c) for c in d["piece_cell"]),
                    tuple(bool(m) for m in d["cell_material"]),
                    tuple(int(c) for c in d["cell_origin"]))


def _decode_state(d: dict) -> TetCells:
    planes = [tuple(int(v) for v in p) for p in d["planes"]]
    pieces = []
    for pd in d["pieces"]:
        facets = {planes[i]: Facet(int(side), bool(cov)) for i, side, cov in pd["facets"]}
        pieces.append(ConvexPiece(tuple(tuple(int(x) for x in v) for v in pd["verts"]),
                                  tuple(frozenset(planes[i] for i in ps) for ps in pd["vplanes"]),
                                  facets))
    return TetCells(tuple(pieces), tuple(int(c) for c in d["piece_cell"]),
                    tuple(bool(m) for m in d["cell_material"]),
                    tuple(int(c) for c in d["cell_origin"]))


def save_state(emb, path: str | os.PathLike) -> None:
    """Write the cutting state of an :class:`~cutfem.EmbeddedMesh` to ``path`` atomically."""
    top = emb.topology
    doc = {"format": FORMAT, "version": VERSION,
           "points": top.X.tolist(), "tets": top.T.tolist(),
           **({"dim": 2} if top.dim == 2 else {}),
           "states": {str(t): _encode_state(st) for t, st in emb.states.items()},
           "copy_origin": emb.copy_origin.tolist(), "node_origin": emb.node_origin.tolist()}
    write_bytes(path, gzip.compress(json.dumps(doc).encode()))


def load_state(path: str | os.PathLike, mesh_type):
    """Read a state written by :func:`save_state` and rebuild the mesh.

    ``mesh_type`` is the embedded-mesh class (:class:`~cutfem.EmbeddedMesh`, whose
    ``load_state`` calls this); the mesh is built by the ``from_states`` of its class for the
    file's dimension.
    """
    try:
        with open(path, "rb") as fh:
            doc = json.loads(gzip.decompress(fh.read()))
    except FileNotFoundError:
        raise CutfemError(f"{path}: no such state file") from None
    except (OSError, EOFError, ValueError) as exc:
        raise CutfemError(f"{path}: not a cutfem state file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise CutfemError(f"{path}: not a cutfem state file")
    if doc.get("version") != VERSION:
        raise CutfemError(f"{path}: state format version {doc.get('version')} is not supported")
    try:
        points, cells = np.array(doc["points"], float), np.array(doc["tets"])
        if doc.get("dim", 3) == 2:
            top = RestTopology2D(make_tri_mesh(points, cells, where=str(path)))
            decode = _decode_polygons
        else:
            top = RestTopology(make_tet_mesh(points, cells, where=str(path)))
            decode = _decode_state
        states = {int(t): decode(d) for t, d in doc["states"].items()}
        emb = mesh_type.for_dimension(top.dim).from_states(top, states)
        emb.copy_origin = np.array(doc["copy_origin"], dtype=np.int64)
        emb.node_origin = np.array(doc["node_origin"], dtype=np.int64)
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise CutfemError(f"{path}: malformed cutfem state file ({type(exc).__name__}: {exc})"
                          ) from None
    return emb
