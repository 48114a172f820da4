"""The output frames of a scene run: volume and surface files per frame, and their series.

A :class:`FrameWriter` writes, for every frame it is given, ``volume_NNNN.vtu`` (the simulation
mesh at rest with the displacement and the selected cell fields) and, unless
``output.surface = false``, ``surface_NNNN.vtp`` (the material surface in the deformed state),
then ``volume.pvd`` / ``surface.pvd``. With ``output.format = "xdmf"`` the volume frames go
into one XDMF series instead (``volume.xdmf``, ``volume.h5``, ``volume_mesh.xdmf``:
:mod:`cutfem.io.xdmf`). The files and arrays are described in ``docs/outputs.md``.
A 2D scene writes triangle cells at z = 0 and, as its surface, the material boundary's segments
as lines; its vectors get a zero z component (a membrane's already have three). It also writes
``material_NNNN.vtp`` and ``material.pvd``: the material itself as triangles in the deformed
state (the fragments of the copies; the simulation mesh's copies span whole triangles).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import frame_name, write_lines, write_pvd, write_surface, write_volume
from ..io.xdmf import XdmfSeries
from .specs import OutputSpec

VOLUME_CELL_FIELDS = ("piece", "parent", "material_fraction", "stress", "von_mises",
                      "strain_energy_density", "error_estimate")
SURFACE_CELL_FIELDS = ("piece", "parent", "stress", "von_mises", "strain_energy_density",
                       "error_estimate")


class FrameWriter:
    """Writes the frames of a run into the directory ``tmp``.

    Attributes
    ----------
    entries : list[dict]
        One entry per written frame: ``index``, ``time``, ``volume`` and ``surface`` file names
        (the ``frames`` list of ``summary.json``).
    """

    def __init__(self, output: OutputSpec, tmp: Path):
        self.output = output
        self.tmp = Path(tmp)
        self.entries: list[dict] = []
        self.blade_entries: list[tuple[float, str]] = []
        self._surface = None                 # (problem, surface, point operator)
        self._material = None                # (mesh, fragment copies, barycentrics) in 2D
        self._xdmf = XdmfSeries(self.tmp / "volume.xdmf") if output.format == "xdmf" else None

    def write(self, t: float, emb, prob, u: np.ndarray, v: np.ndarray | None,
              fields: dict) -> None:
        """Write frame number ``len(entries)`` at time (or load factor) ``t``."""
        index = len(self.entries)
        vname = self._write_volume(index, t, emb, prob, u, v, fields)
        sname = self._write_surface(index, emb, prob, u, v, fields) if self.output.surface \
            else None
        entry = {"index": index, "time": float(t), "volume": vname, "surface": sname}
        if emb.dim == 2:
            entry["material"] = self._write_material(index, emb, prob, u, fields)
        self.entries.append(entry)

    def write_blades(self, t: float, strips: list) -> None:
        """``blade_NNNN.vtp`` for the frame just written: the triangles the blades swept since
        the previous frame, in world coordinates where they were cut (cell data ``blade``, the
        index of the ``[[blade]]``, and ``step``, the time step)."""
        index = len(self.blade_entries)
        pts, tris, blade, step, n = [], [], [], [], 0
        for b, k, rec in strips:
            pts.append(rec.points)
            tris.append(np.asarray(rec.tris) + n)
            n += len(rec.points)
            blade += [b] * len(rec.tris)
            step += [k] * len(rec.tris)
        P = np.vstack(pts) if pts else np.zeros((0, 3))
        T = np.vstack(tris) if tris else np.zeros((0, 3), dtype=np.int64)
        name = frame_name("blade", index, "vtp")
        write_surface(self.tmp / name, P, T, cell_data={"blade": np.array(blade, np.int64),
                                                        "step": np.array(step, np.int64)})
        self.blade_entries.append((float(t), name))

    def write_series(self) -> None:
        """The ``.pvd`` collections of the frames written (and the XDMF series' last part)."""
        e = self.entries
        if self._xdmf is not None:
            self._xdmf.close()
        else:
            write_pvd(self.tmp / "volume.pvd", [(f["time"], f["volume"]) for f in e])
        if self.output.surface:
            write_pvd(self.tmp / "surface.pvd", [(f["time"], f["surface"]) for f in e])
        if self.blade_entries:
            write_pvd(self.tmp / "blade.pvd", self.blade_entries)
        if e and "material" in e[0]:
            write_pvd(self.tmp / "material.pvd", [(f["time"], f["material"]) for f in e])

    def _write_material(self, index: int, emb, prob, u, fields: dict) -> str:
        """The deformed material of a 2D mesh as triangles (its fragments)."""
        if self._material is None or self._material[0] is not emb:
            self._material = (emb, *emb.fragment_embedding())
        _, el, bary = self._material
        disc = prob.disc
        nodes = emb.copy_nodes[el]                                     # (k, 3)
        x = _xyz(emb.mesh.p.T)[nodes] + _xyz(disc.node_displacements(u))[nodes]
        pos = np.einsum("kvi,kid->kvd", bary, x).reshape(-1, 3)
        disp = np.einsum("kvi,kid->kvd", bary,
                         _xyz(disc.node_displacements(u))[nodes]).reshape(-1, 3)
        want = set(self.output.fields)
        cell = {"piece": emb.pieces[el], "parent": emb.element_parent[el],
                **{k: np.asarray(f)[el] for k, f in fields.items()}}
        cdata = {k: cell[k] for k in SURFACE_CELL_FIELDS if k in want}
        name = frame_name("material", index, "vtp")
        write_surface(self.tmp / name, pos, np.arange(len(pos)).reshape(-1, 3),
                      point_data={"displacement": disp} if "displacement" in want else {},
                      cell_data=cdata)
        return name

    def _write_volume(self, index: int, t: float, emb, prob, u, v, fields: dict) -> str:
        out, disc = self.output, prob.disc
        want = set(out.fields)
        cell = {"piece": emb.pieces, "parent": emb.element_parent,
                "material_fraction": emb.material_fraction, **fields}
        cdata = {k: np.asarray(cell[k]) for k in VOLUME_CELL_FIELDS if k in want}
        p2 = None
        if out.p2_output:
            p2 = (_xyz(disc.doflocs), disc.element_dofs)
            U = _xyz(u.reshape(-1, disc.components))
            V = None if v is None else _xyz(v.reshape(-1, disc.components))
        else:
            U = _xyz(disc.node_displacements(u))
            V = None if v is None else _xyz(disc.node_displacements(v))
        pdata = {}
        if "displacement" in want:
            pdata["displacement"] = U
        if "velocity" in want and V is not None:
            pdata["velocity"] = V
        if self._xdmf is not None:
            points, cells = p2 if p2 is not None else (emb.mesh.p.T, emb.mesh.t.T)
            self._xdmf.write_frame(t, points, cells, pdata, cdata)
            return self._xdmf.path.name
        name = frame_name("volume", index, "vtu")
        write_volume(self.tmp / name, _xyz(emb.mesh.p.T), emb.mesh.t.T, point_data=pdata,
                     cell_data=cdata, p2=p2)
        return name

    def _write_surface(self, index: int, emb, prob, u, v, fields: dict) -> str:
        want = set(self.output.fields)
        s, op = self._surface_of(prob)
        m = prob.disc.components
        su = _xyz((op @ u).reshape(-1, m))
        spd = {}
        if "displacement" in want:
            spd["displacement"] = su
        if "velocity" in want and v is not None:
            spd["velocity"] = _xyz((op @ v).reshape(-1, m))
        lines = hasattr(s, "segments")                 # a 2D mesh's boundary segments
        te = np.asarray(s.segment_element if lines else s.triangle_element)
        scell = {"piece": np.asarray(s.segment_piece if lines else s.triangle_piece),
                 "parent": emb.element_parent[te],
                 **{k: np.asarray(f)[te] for k, f in fields.items()}}
        scd = {k: scell[k] for k in SURFACE_CELL_FIELDS if k in want}
        name = frame_name("surface", index, "vtp")
        points = _xyz(np.asarray(s.points)) + su
        if lines:
            write_lines(self.tmp / name, points, s.segments, point_data=spd, cell_data=scd)
        else:
            write_surface(self.tmp / name, points, s.triangles, point_data=spd, cell_data=scd)
        return name

    def _surface_of(self, prob):
        """The material surface of ``prob`` and its interpolation operator (kept per problem)."""
        if self._surface is None or self._surface[0] is not prob:
            s = prob.surface
            self._surface = (prob, s, prob.disc.point_operator(s.vertex_element, s.vertex_bary))
        return self._surface[1], self._surface[2]


def _xyz(a: np.ndarray) -> np.ndarray:
    """Points or vectors (n, 2) of a 2D scene with a zero third component; (n, 3) unchanged."""
    a = np.asarray(a, dtype=float)
    return np.column_stack([a, np.zeros(len(a))]) if a.shape[1] == 2 else a
