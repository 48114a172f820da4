"""The output frames of a scene run: volume and surface files per frame, and their series.

A :class:`FrameWriter` writes, for every frame it is given, ``volume_NNNN.vtu`` (the simulation
mesh at rest with the displacement and the selected cell fields) and, unless
``output.surface = false``, ``surface_NNNN.vtp`` (the material surface in the deformed state),
then ``volume.pvd`` / ``surface.pvd``. The files and arrays are described in ``docs/outputs.md``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import frame_name, write_pvd, write_surface, write_volume
from .specs import OutputSpec

VOLUME_CELL_FIELDS = ("piece", "parent", "material_fraction", "stress", "von_mises",
                      "strain_energy_density")
SURFACE_CELL_FIELDS = ("piece", "parent", "stress", "von_mises", "strain_energy_density")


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
        self._surface = None                 # (problem, surface, point operator)

    def write(self, t: float, emb, prob, u: np.ndarray, v: np.ndarray | None,
              fields: dict) -> None:
        """Write frame number ``len(entries)`` at time (or load factor) ``t``."""
        index = len(self.entries)
        vname = self._write_volume(index, emb, prob, u, v, fields)
        sname = self._write_surface(index, emb, prob, u, v, fields) if self.output.surface \
            else None
        self.entries.append({"index": index, "time": float(t), "volume": vname,
                             "surface": sname})

    def write_series(self) -> None:
        """The ``.pvd`` collections of the frames written."""
        e = self.entries
        write_pvd(self.tmp / "volume.pvd", [(f["time"], f["volume"]) for f in e])
        if self.output.surface:
            write_pvd(self.tmp / "surface.pvd", [(f["time"], f["surface"]) for f in e])

    def _write_volume(self, index: int, emb, prob, u, v, fields: dict) -> str:
        out, disc = self.output, prob.disc
        want = set(out.fields)
        cell = {"piece": emb.pieces, "parent": emb.element_parent,
                "material_fraction": emb.material_fraction, **fields}
        cdata = {k: np.asarray(cell[k]) for k in VOLUME_CELL_FIELDS if k in want}
        p2 = None
        if out.p2_output:
            p2 = (disc.doflocs, disc.element_dofs)
            U = u.reshape(-1, 3)
            V = None if v is None else v.reshape(-1, 3)
        else:
            U = disc.node_displacements(u)
            V = None if v is None else disc.node_displacements(v)
        pdata = {}
        if "displacement" in want:
            pdata["displacement"] = U
        if "velocity" in want and V is not None:
            pdata["velocity"] = V
        name = frame_name("volume", index, "vtu")
        write_volume(self.tmp / name, emb.mesh.p.T, emb.mesh.t.T, point_data=pdata,
                     cell_data=cdata, p2=p2)
        return name

    def _write_surface(self, index: int, emb, prob, u, v, fields: dict) -> str:
        want = set(self.output.fields)
        s, op = self._surface_of(prob)
        su = (op @ u).reshape(-1, 3)
        spd = {}
        if "displacement" in want:
            spd["displacement"] = su
        if "velocity" in want and v is not None:
            spd["velocity"] = (op @ v).reshape(-1, 3)
        te = np.asarray(s.triangle_element)
        scell = {"piece": np.asarray(s.triangle_piece), "parent": emb.element_parent[te],
                 **{k: np.asarray(f)[te] for k, f in fields.items()}}
        scd = {k: scell[k] for k in SURFACE_CELL_FIELDS if k in want}
        name = frame_name("surface", index, "vtp")
        write_surface(self.tmp / name, np.asarray(s.points) + su, s.triangles,
                      point_data=spd, cell_data=scd)
        return name

    def _surface_of(self, prob):
        """The material surface of ``prob`` and its interpolation operator (kept per problem)."""
        if self._surface is None or self._surface[0] is not prob:
            s = prob.surface
            self._surface = (prob, s, prob.disc.point_operator(s.vertex_element, s.vertex_bary))
        return self._surface[1], self._surface[2]
