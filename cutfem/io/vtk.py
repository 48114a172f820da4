"""VTK output for ParaView: volume meshes (.vtu), surfaces (.vtp) and time series (.pvd).

Array conventions (the contract of ``docs/outputs.md``):

* vectors (``displacement``, ``velocity``...) have shape ``(n, 3)``;
* symmetric tensors (``stress``, ``strain``) have shape ``(n, 6)`` in **Voigt order**
  ``xx, yy, zz, yz, xz, xy``. The files name the components (``ComponentName0..5``) so that
  ParaView shows ``xx ... xy`` rather than its own default labels, which assume the different
  order ``XX, YY, ZZ, XY, YZ, XZ``;
* scalars have shape ``(n,)``.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import meshio
import numpy as np

from .atomic import OutputError, write_text, write_with

#: Component order of symmetric tensors (Voigt notation).
VOIGT = ("xx", "yy", "zz", "yz", "xz", "xy")

#: Arrays of six components that are written with the :data:`VOIGT` component names.
TENSOR_ARRAYS = frozenset({"stress", "strain"})


def frame_name(stem: str, index: int, ext: str) -> str:
    """File name of frame ``index`` of a series, e.g. ``frame_name("volume", 3, "vtu")``.

    Returns ``"volume_0003.vtu"``: four digits, more when ``index >= 10000``.
    """
    if index < 0:
        raise OutputError(f"frame index must be >= 0, got {index}")
    return f"{stem}_{index:04d}.{ext.lstrip('.')}"


def _points(points, where: str) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise OutputError(f"{where}: points must have shape (n, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise OutputError(f"{where}: points contain NaN or inf")
    return p


def _cells(cells, n_points: int, width: int, where: str) -> np.ndarray:
    c = np.asarray(cells)
    if c.ndim != 2 or c.shape[1] != width:
        raise OutputError(f"{where}: cells must have shape (m, {width}), got {c.shape}")
    if c.size and not np.issubdtype(c.dtype, np.integer):
        raise OutputError(f"{where}: cell indices must be integers, got dtype {c.dtype}")
    c = c.astype(np.int64)
    if c.size and (c.min() < 0 or c.max() >= n_points):
        raise OutputError(f"{where}: cell indices must lie in [0, {n_points}), "
                          f"got [{c.min()}, {c.max()}]")
    return c


def _arrays(data: Mapping | None, n: int, kind: str, where: str) -> dict[str, np.ndarray]:
    """Check that every array of ``data`` has ``n`` rows; tensors must have 6 columns."""
    out = {}
    for name, values in (data or {}).items():
        a = np.asarray(values)
        if a.dtype == bool:
            a = a.astype(np.uint8)
        if a.ndim not in (1, 2) or a.shape[0] != n:
            raise OutputError(f"{where}: {kind} data {name!r} must have {n} rows (shape (n,) "
                              f"or (n, k)), got shape {a.shape}")
        if name in TENSOR_ARRAYS and (a.ndim != 2 or a.shape[1] != 6):
            raise OutputError(f"{where}: {kind} data {name!r} is a symmetric tensor and must "
                              f"have shape (n, 6) in Voigt order {VOIGT}, got {a.shape}")
        out[str(name)] = np.ascontiguousarray(a)
    return out


def _name_tensor_components(vtu: Path, names: set[str]) -> None:
    """Add ``ComponentName0..5`` attributes to the tensor arrays of a meshio-written .vtu."""
    if not names:
        return
    tree = ET.parse(vtu)
    for da in tree.getroot().iter("DataArray"):
        if da.get("Name") in names:
            for i, comp in enumerate(VOIGT):
                da.set(f"ComponentName{i}", comp)
    tree.write(vtu, xml_declaration=True, encoding="utf-8")


def write_volume(path: str | os.PathLike, points, tets, point_data: Mapping | None = None,
                 cell_data: Mapping | None = None,
                 p2: tuple[np.ndarray, np.ndarray] | None = None) -> Path:
    """Write a tetrahedral or triangle mesh with data to a VTK unstructured-grid file (.vtu),
    atomically.

    Parameters
    ----------
    path
        Output file; should end in ``.vtu``.
    points : (n, 3) array
        Node positions (rest or deformed: the caller decides; a 2D mesh has z = 0).
    tets : (m, 4) or (m, 3) int array
        Tetrahedra, or triangles.
    point_data : dict of name -> (n,) or (n, k) array
        Nodal fields. With ``p2`` they are given on the P2 points (``points10``).
    cell_data : dict of name -> (m,) or (m, k) array
        Element fields; ``stress`` and ``strain`` must be (m, 6) in Voigt order.
    p2 : (points10, tets10), optional
        Write quadratic ``tetra10`` cells instead: ``points10`` (N, 3) and ``tets10`` (m, 10)
        in VTK node order (the four vertices, then the mid-edge nodes of the edges
        01, 12, 02, 03, 13, 23); for triangles quadratic ``triangle6`` cells (m, 6), the mid-edge
        nodes of the edges 01, 12, 20. ``points`` and ``tets`` are then only used to check that
        the vertices agree.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    where = str(path)
    pts = _points(points, where)
    nv = 3 if np.ndim(tets) == 2 and np.shape(tets)[1] == 3 else 4
    cells = _cells(tets, len(pts), nv, where)
    cell_type, quadratic, n2 = ("tetra", "tetra10", 10) if nv == 4 else ("triangle", "triangle6", 6)
    if p2 is not None:
        pts10 = _points(p2[0], f"{where} (p2)")
        cells10 = _cells(p2[1], len(pts10), n2, f"{where} (p2)")
        if len(cells10) != len(cells):
            raise OutputError(f"{where}: p2 has {len(cells10)} cells, the mesh {len(cells)}")
        if not np.allclose(pts10[cells10[:, :nv]], pts[cells], rtol=1e-12, atol=1e-12):
            raise OutputError(f"{where}: the vertices of the p2 cells differ from the mesh")
        pts, cells, cell_type = pts10, cells10, quadratic
    pdata = _arrays(point_data, len(pts), "point", where)
    cdata = _arrays(cell_data, len(cells), "cell", where)
    mesh = meshio.Mesh(pts, [(cell_type, cells)], point_data=pdata,
                       cell_data={k: [v] for k, v in cdata.items()})
    tensors = TENSOR_ARRAYS & (set(pdata) | set(cdata))

    def writer(tmp: Path) -> None:
        meshio.write(tmp, mesh, file_format="vtu")
        _name_tensor_components(tmp, tensors)

    return write_with(path, writer, suffix=".vtu")


def write_surface(path: str | os.PathLike, points, triangles,
                  point_data: Mapping | None = None, cell_data: Mapping | None = None) -> Path:
    """Write a triangle surface with data to a VTK polydata file (.vtp), atomically.

    Parameters
    ----------
    path
        Output file; should end in ``.vtp``.
    points : (n, 3) array
        Vertex positions.
    triangles : (m, 3) int array
        Triangles.
    point_data, cell_data : dict of name -> array
        As in :func:`write_volume`.
    """
    return _write_polydata(path, points, triangles, "faces", point_data, cell_data)


def write_lines(path: str | os.PathLike, points, segments,
                point_data: Mapping | None = None, cell_data: Mapping | None = None) -> Path:
    """Write line segments with data to a VTK polydata file (.vtp), atomically: as
    :func:`write_surface`, with ``segments`` (m, 2) int array written as VTK line cells."""
    return _write_polydata(path, points, segments, "lines", point_data, cell_data)


def _write_polydata(path, points, cells, kind: str, point_data, cell_data) -> Path:
    """Write triangles (``kind`` ``"faces"``) or segments (``"lines"``) as VTK polydata."""
    import pyvista as pv

    where = str(path)
    pts = _points(points, where)
    cells = _cells(cells, len(pts), 3 if kind == "faces" else 2, where)
    pdata = _arrays(point_data, len(pts), "point", where)
    cdata = _arrays(cell_data, len(cells), "cell", where)
    flat = np.hstack([np.full((len(cells), 1), cells.shape[1], dtype=np.int64), cells]).ravel()
    poly = pv.PolyData(pts, **{kind: flat}) if len(cells) else pv.PolyData(pts)
    for data, arrays in ((poly.point_data, pdata), (poly.cell_data, cdata)):
        for name, values in arrays.items():
            data[name] = values
            if name in TENSOR_ARRAYS:
                array = data.GetArray(name)
                for i, comp in enumerate(VOIGT):
                    array.SetComponentName(i, comp)
    return write_with(path, lambda tmp: poly.save(tmp, binary=True), suffix=".vtp")


def write_embedded(path: str | os.PathLike, emb, positions: np.ndarray | None = None,
                   point_data: Mapping | None = None,
                   cell_data: Mapping | None = None) -> tuple[str, str]:
    """Write an embedded mesh (``.vtu``) and its material surface (``_surface.vtp``), or for a
    2D mesh its material boundary as lines (``_boundary.vtp``).

    Parameters
    ----------
    path : str or path
        The volume file; ``.vtu`` is appended when missing, the surface file is
        ``<stem>_surface.vtp`` (``<stem>_boundary.vtp`` in 2D).
    emb : EmbeddedMesh
        Read through its public attributes (``dim``, ``mesh``, ``copy_nodes``, ``pieces``,
        ``element_parent``, ``material_fraction``, ``material_surface()``).
    positions : ndarray (n_nodes, 3), optional
        Checked current node positions (default: rest); they add point data ``displacement``.
        A 2D mesh takes (n_nodes, 2), or (n_nodes, 3) for a sheet moving in space; 2D points
        are written with z = 0.
    point_data : mapping, optional
        Point arrays of the simulation nodes; the surface gets them interpolated.
    cell_data : mapping, optional
        Further cell arrays of the copies (e.g. ``error_estimate``), beside ``piece``,
        ``parent`` and ``material_fraction``.

    Returns
    -------
    (volume path, surface path)
    """
    path = os.fspath(path)
    stem = path[:-4] if path.endswith(".vtu") else path
    two = getattr(emb, "dim", 3) == 2
    vol_path, surf_path = stem + ".vtu", stem + ("_boundary.vtp" if two else "_surface.vtp")
    rest = _xyz(emb.mesh.p.T)
    x = rest if positions is None else _xyz(positions)
    pdata = dict(point_data or {})
    if positions is not None:
        pdata.setdefault("displacement", x - rest)
    write_volume(vol_path, x, emb.copy_nodes, point_data=pdata,
                 cell_data={"piece": emb.pieces, "parent": emb.element_parent,
                            "material_fraction": emb.material_fraction, **(cell_data or {})})
    s = emb.material_surface()
    sdata = {k: np.einsum("nk,nk...->n...", s.vertex_bary,
                          np.asarray(v)[s.element_nodes[s.vertex_element]])
             for k, v in pdata.items()}
    if two:
        write_lines(surf_path, s.positions(x), s.segments, point_data=sdata,
                    cell_data={"piece": s.segment_piece, "cut": s.segment_cut,
                               "parent": emb.element_parent[s.segment_element]})
    else:
        write_surface(surf_path, s.positions(x), s.triangles, point_data=sdata,
                      cell_data={"piece": s.triangle_piece,
                                 "parent": emb.element_parent[s.triangle_element]})
    return vol_path, surf_path


def _xyz(points) -> np.ndarray:
    """Points as (n, 3): 2D points get z = 0."""
    p = np.asarray(points, dtype=float)
    return np.column_stack([p, np.zeros(len(p))]) if p.ndim == 2 and p.shape[1] == 2 else p


def write_pvd(path: str | os.PathLike, entries: Sequence[tuple[float, str]]) -> Path:
    """Write a ParaView collection (.pvd) that lists the frames of a time series, atomically.

    Parameters
    ----------
    path
        Output file, ending in ``.pvd``.
    entries : list of (time, filename)
        One entry per frame, in strictly increasing time; ``filename`` is relative to the
        directory of ``path`` (ParaView resolves it from there).
    """
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    collection = ET.SubElement(root, "Collection")
    previous = -math.inf
    for i, (time, name) in enumerate(entries):
        t = float(time)
        if not math.isfinite(t) or t <= previous:
            raise OutputError(f"{path}: entry {i}: times must be finite and strictly "
                              f"increasing, got {t} after {previous}")
        if Path(name).is_absolute() or ".." in Path(name).parts:
            raise OutputError(f"{path}: entry {i}: file {name!r} must be relative to the "
                              "directory of the .pvd file")
        previous = t
        ET.SubElement(collection, "DataSet", timestep=repr(t), group="", part="0",
                      file=Path(name).as_posix())
    ET.indent(root)
    text = '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
    return write_text(path, text)
