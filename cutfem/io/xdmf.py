"""XDMF + HDF5 output of the volume series, for MPI finite-element codes, ParaView and VisIt.

:class:`XdmfSeries` writes, through meshio's XDMF time-series writer:

* ``volume.xdmf`` + ``volume.h5``: the series; one ``Grid`` per frame in a temporal
  collection, with the same arrays as the ``.vtu`` frames (``docs/outputs.md``). The mesh is
  stored once (a ``Grid`` named ``mesh``) and the frames include it; a run whose mesh changes
  (progressive cuts) stores each new mesh once more (``mesh_1``, ``mesh_2``...) and its frames
  include that one.
* ``volume_mesh.xdmf``: the meshes again (the same HDF5 datasets, no copy) with their cell tags,
  in the layout DOLFINx's ``XDMFFile.read_mesh`` and ``read_meshtags`` read: for every mesh a
  ``Grid`` ``mesh`` (``mesh_1``...) and the integer tags ``piece`` and ``parent``
  (``piece_1``...).

Symmetric tensors (``stress``) are written as XDMF ``Tensor6`` in XDMF's component order
``xx, xy, xz, yy, yz, zz`` (not the Voigt order of the ``.vtu`` files), so that readers that
expand them to 3 x 3 (ParaView, VTK) get the right tensor.

Files are written in a hidden temporary folder beside the target and moved into place when
:meth:`XdmfSeries.close` succeeds (the ``.h5`` first), so a reader never sees a partial file.
"""

from __future__ import annotations

import copy
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

import meshio.xdmf
import numpy as np

from .atomic import OutputError, commit, write_text

#: Voigt component order (``cutfem.io.VOIGT``) -> XDMF ``Tensor6`` order xx, xy, xz, yy, yz, zz.
VOIGT_TO_XDMF = (0, 5, 4, 1, 3, 2)

#: Cell arrays that are written as integer cell tags for DOLFINx.
TAGS = ("piece", "parent")

_CELL_TYPES = {4: "tetra", 10: "tetra10"}


class _Writer(meshio.xdmf.TimeSeriesWriter):
    """meshio's time-series writer with its HDF5 file beside the XDMF file (meshio 5.3 opens
    it in the current directory)."""

    def __enter__(self):
        import h5py

        self.h5_filename = str(self.filename.with_suffix(".h5"))
        self.h5_file = h5py.File(self.h5_filename, "w")
        return self


def _check(name: str, values, rows: int, where: str) -> np.ndarray:
    a = np.asarray(values)
    if a.ndim not in (1, 2) or a.shape[0] != rows:
        raise OutputError(f"{where}: {name!r} must have {rows} rows, got shape {a.shape}")
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        raise OutputError(f"{where}: {name!r} contains NaN or inf")
    return np.ascontiguousarray(a)


class XdmfSeries:
    """Writes the frames of a volume series into ``path`` (``.xdmf``) and its ``.h5`` file.

    Parameters
    ----------
    path
        The ``.xdmf`` file; ``path.with_suffix(".h5")`` and ``<stem>_mesh.xdmf`` are written
        beside it. Its directory must exist.

    Examples
    --------
    >>> with XdmfSeries("out/volume.xdmf") as series:             # doctest: +SKIP
    ...     series.write_frame(1.0, points, tets, {"displacement": u}, {"piece": piece})
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if self.path.suffix != ".xdmf":
            raise OutputError(f"{self.path}: an XDMF series file must end in .xdmf")
        if not self.path.parent.is_dir():
            raise OutputError(f"{self.path}: directory {self.path.parent} does not exist")
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.stem}.", suffix=".tmp",
                                          dir=self.path.parent))
        self._writer = _Writer(self._tmp / self.path.name).__enter__()
        self._mesh: tuple[np.ndarray, np.ndarray] | None = None
        self._tag_grids: list[ET.Element] = []
        self.frames = 0
        self.meshes = 0

    def __enter__(self) -> XdmfSeries:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def write_frame(self, t: float, points, cells, point_data: Mapping | None = None,
                    cell_data: Mapping | None = None) -> None:
        """Append the frame at time ``t``: ``points`` (n, 3), ``cells`` (m, 4) tetrahedra or
        (m, 10) ``tetra10`` in VTK node order, arrays by name (``stress`` in Voigt order)."""
        where = f"{self.path} (frame {self.frames})"
        pts = _check("points", np.asarray(points, float), len(points), where)
        cel = np.asarray(cells, dtype=np.int64)
        if pts.ndim != 2 or pts.shape[1] != 3 or cel.ndim != 2 or cel.shape[1] not in (4, 10):
            raise OutputError(f"{where}: expected points (n, 3) and cells (m, 4) or (m, 10), "
                              f"got {pts.shape} and {cel.shape}")
        pdata = {k: _check(k, v, len(pts), where) for k, v in (point_data or {}).items()}
        cdata = {k: _check(k, v, len(cel), where) for k, v in (cell_data or {}).items()}
        if "stress" in cdata:
            cdata["stress"] = cdata["stress"][:, list(VOIGT_TO_XDMF)]
        if self._mesh is None or not (np.array_equal(pts, self._mesh[0])
                                      and np.array_equal(cel, self._mesh[1])):
            self._new_mesh(pts, cel, cdata)
        self._writer.write_data(float(t), point_data=pdata,
                                cell_data={k: [v] for k, v in cdata.items()})
        self.frames += 1

    def _new_mesh(self, pts: np.ndarray, cel: np.ndarray, cdata: Mapping) -> None:
        suffix = f"_{self.meshes}" if self.meshes else ""
        w = self._writer
        w.mesh_name = f"mesh{suffix}"
        w.write_points_cells(pts, [(_CELL_TYPES[cel.shape[1]], cel)])
        grid = w.domain.findall("Grid")[-1]
        self._tag_grids.append(copy.deepcopy(grid))
        for tag in TAGS:
            if tag in cdata:
                tg = ET.Element("Grid", Name=f"{tag}{suffix}", GridType="Uniform")
                tg.extend(copy.deepcopy(list(grid)))
                values = np.asarray(cdata[tag], dtype=np.int32)
                att = ET.SubElement(tg, "Attribute", Name=tag, AttributeType="Scalar",
                                    Center="Cell")
                item = ET.SubElement(att, "DataItem", DataType="Int", Precision="4",
                                     Dimensions=str(len(values)), Format="HDF")
                item.text = w.numpy_to_xml_string(values)
                self._tag_grids.append(tg)
        self._mesh = (pts, cel)
        self.meshes += 1

    def close(self) -> Path:
        """Finish the files and move them into place; returns the ``.xdmf`` path."""
        if self._writer is None:
            return self.path
        try:
            self._writer.__exit__(None, None, None)
            self._writer = None
            mesh_file = self.path.with_name(f"{self.path.stem}_mesh.xdmf")
            root = ET.Element("Xdmf", Version="3.0")
            ET.SubElement(root, "Domain").extend(self._tag_grids)
            ET.indent(root)
            write_text(self._tmp / mesh_file.name, ET.tostring(root, encoding="unicode"))
            h5 = self.path.with_suffix(".h5")
            for name in (h5.name, mesh_file.name, self.path.name):   # the data first
                commit(self._tmp / name, self.path.parent / name)
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        """Drop everything written so far (the target files stay as they were)."""
        if self._writer is not None:
            try:
                self._writer.h5_file.close()
            finally:
                self._writer = None
        shutil.rmtree(self._tmp, ignore_errors=True)


def read_frame(path: str | os.PathLike, index: int = -1):
    """Frame ``index`` of an XDMF volume series as a ``pyvista.UnstructuredGrid`` (VTK's XDMF
    reader; the stress as a 3 x 3 tensor, 9 components)."""
    import pyvista as pv

    reader = pv.get_reader(str(path))
    times = list(reader.time_values)
    if not times:
        raise OutputError(f"{path}: not an XDMF time series")
    try:
        reader.set_active_time_value(times[index])
    except IndexError:
        raise OutputError(f"{path}: frame {index} does not exist (there are {len(times)})") \
            from None
    blocks = reader.read()
    return blocks[blocks.keys().index("TimeSeries_meshio")]


def tensor_from_xdmf(values) -> np.ndarray:
    """Voigt-order (``xx, yy, zz, yz, xz, xy``) components of XDMF ``Tensor6`` values."""
    a = np.asarray(values)
    out = np.empty_like(a)
    out[:, list(VOIGT_TO_XDMF)] = a
    return out
