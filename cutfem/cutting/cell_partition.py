"""What the material cells of one element answer in any dimension: cells, their pieces, their
exact measures, and the same partition with other material flags.

The shared part of :class:`~cutfem.cutting.cells.TetCells` (convex pieces of a tetrahedron)
and :class:`~cutfem.cutting.cells2d.TriCells` (convex polygons of a triangle).
"""

from __future__ import annotations

from fractions import Fraction
from functools import cached_property


class CellPartition:
    """Mixin for the cells of one element: needs the attributes below, :meth:`_piece_measure`
    (exact volume or area of a piece) and :meth:`_with_flags` (the same partition with other
    material flags and origins).

    Attributes
    ----------
    pieces : tuple
        Exact convex partition of the element.
    piece_cell : tuple of int
        Cell of each piece; cells are numbered 0..n_cells-1 in order of first piece.
    cell_material : tuple of bool
        Whether each cell is material (False for cells removed by carving).
    cell_origin : tuple of int
        Cell of the previous state that each cell came from.
    """

    @property
    def n_cells(self) -> int:
        return len(self.cell_material)

    @property
    def flat(self):
        """The compiled kernel's flat state of the cells, or None (held as pieces; the 2D cells
        always are)."""
        return None

    def material_cells(self) -> list[int]:
        return [c for c, m in enumerate(self.cell_material) if m]

    def cell_pieces(self, cell: int) -> list:
        return [p for p, c in zip(self.pieces, self.piece_cell, strict=True) if c == cell]

    def with_material(self, material):
        """The same partition and cells with another material flag per cell (each cell its own
        origin); exact measures already computed are kept."""
        flags = tuple(bool(m) for m in material)
        if len(flags) != self.n_cells:
            raise ValueError(f"{len(flags)} material flags for {self.n_cells} cells")
        out = self._with_flags(flags, tuple(range(self.n_cells)))
        if "cell_volumes" in self.__dict__:
            out.__dict__["cell_volumes"] = self.cell_volumes
        return out

    @cached_property
    def cell_volumes(self) -> tuple[Fraction, ...]:
        """Exact measure (volume, area) of each cell (computed once per state)."""
        vol = [Fraction(0)] * self.n_cells
        for p, c in zip(self.pieces, self.piece_cell, strict=True):
            vol[c] += self._piece_measure(p)
        return tuple(vol)
