"""Exceptions raised by cutfem.

Every error that a user can cause (a bad file, a bad array, a bad scene) is a subclass of
:class:`CutfemError`, so ``except cutfem.CutfemError`` catches all of them and nothing else.
The messages say what is wrong and where (file, entity index, key path).
"""

from __future__ import annotations


class CutfemError(Exception):
    """Base class of all errors raised by cutfem for bad input or failed computations."""


class MeshError(CutfemError, ValueError):
    """A tetrahedral mesh is malformed (bad shape, NaN coordinates, inverted elements...)."""


class SurfaceError(CutfemError, ValueError):
    """A cutting or carving surface is malformed (NaN, degenerate triangles, not closed...)."""


class CutError(CutfemError):
    """A cut cannot be applied (for example positions that flatten an element)."""


class InputError(CutfemError, ValueError):
    """An argument of a cutfem call is invalid (a non-finite value, a point outside the mesh,
    mismatched shapes); raised by the library layers below the scene format."""


class RegionError(InputError):
    """A geometric region is malformed or selects nothing (no DOF, no surface triangle)."""


class SceneError(InputError):
    """A scene file or scene description is invalid; the message names the key path."""


class ResourceError(CutfemError, MemoryError):
    """A step would need more memory than is available (see :mod:`cutfem.resources`).

    Raised before the allocation, from an estimate, or when a ``MemoryError`` happens anyway;
    the message says what was being built, the estimate and the available memory.

    Attributes
    ----------
    needed, available : int or None
        The estimate and the available memory, in bytes (None where not known).
    what : str
        What was being built.
    """

    def __init__(self, message: str, needed: int | None = None, available: int | None = None,
                 what: str = ""):
        super().__init__(message)
        self.needed = needed
        self.available = available
        self.what = what


class StudyError(SceneError):
    """A study file or study description is invalid, or a study cannot run (for example its
    scheduler cannot be reached); the message names the file and the key path."""


class SolverError(CutfemError, RuntimeError):
    """A linear or nonlinear solve failed."""


class SingularSystemError(SolverError):
    """A static problem has no unique solution, e.g. a piece with no Dirichlet support.

    Attributes
    ----------
    pieces : list[int]
        Labels of the pieces that float freely.
    free_modes : dict[int, int]
        Number of free rigid modes of each of those pieces.
    idle_conditions : list[int]
        Dirichlet conditions (indices into ``Problem.dirichlet``) that hold no material.
    """

    def __init__(self, message: str, pieces: list[int] | None = None,
                 free_modes: dict[int, int] | None = None,
                 idle_conditions: list[int] | None = None):
        super().__init__(message)
        self.pieces = list(pieces or [])
        self.free_modes = dict(free_modes or {})
        self.idle_conditions = list(idle_conditions or [])


class CutfemWarning(UserWarning):
    """A questionable but solvable input, e.g. a boundary condition that holds no material."""


class ConvergenceError(SolverError):
    """Newton did not converge; ``history`` holds the residual norms of every iteration."""

    def __init__(self, message: str, history: list[float] | None = None):
        super().__init__(message)
        self.history = list(history or [])
