"""Off-screen pictures of results: the deformed material surface of a ``cutfem run`` output.

``cutfem render DIR --out picture.png [--color piece|displacement]`` calls :func:`render`. The
picture is drawn with pyvista off screen (no display needed) from the surface frame
(``surface_NNNN.vtp``, already in the deformed state; for a 2D run the material triangles
``material_NNNN.vtp``); when a run wrote no surface
(``output.surface = false``) the boundary of the warped volume frame is drawn instead.

Example
-------
>>> from cutfem.render import render
>>> render("results/fig4", "fig4.png", color="piece")             # doctest: +SKIP
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .errors import CutfemError
from .io.atomic import make_parent_dir
from .io.xdmf import read_frame

COLORS = ("piece", "displacement")
#: Picture formats (file name suffixes) the off-screen renderer writes.
PICTURE_SUFFIXES = (".png", ".jpeg", ".jpg", ".bmp", ".tif", ".tiff")


def picture_path(out: str | os.PathLike) -> Path:
    """The file a picture is written to: ``out``, with ``.png`` added when it has no suffix.

    Raises
    ------
    CutfemError
        For a suffix that is not a picture format (:data:`PICTURE_SUFFIXES`).
    """
    out = Path(out)
    if not out.suffix:
        return out.with_name(out.name + ".png")
    if out.suffix.lower() not in PICTURE_SUFFIXES:
        raise CutfemError(f"render: {out}: unsupported picture format {out.suffix!r}; use one "
                          f"of {', '.join(PICTURE_SUFFIXES)}")
    return out


def _pvd_files(pvd: Path) -> list[str]:
    try:
        root = ET.parse(pvd).getroot()
    except (OSError, ET.ParseError) as exc:
        raise CutfemError(f"{pvd}: cannot be read as a .pvd collection ({exc})") from None
    return [ds.get("file") for ds in root.iter("DataSet")]


def frame_files(directory: str | os.PathLike) -> list[tuple[str | None, str]]:
    """(surface file or None, volume file) of every frame of an output directory, in order."""
    d = Path(directory)
    if not d.is_dir():
        raise CutfemError(f"{d}: no such output directory")
    summary = d / "summary.json"
    if summary.is_file():
        try:
            frames = json.loads(summary.read_text())["frames"]
            # a 2D run's material (its fragments as triangles) is the picture of it
            return [(f.get("material") or f.get("surface"), f["volume"]) for f in frames]
        except (ValueError, KeyError, TypeError):
            pass
    if (d / "volume.pvd").is_file():
        vols = _pvd_files(d / "volume.pvd")
        surfs = _pvd_files(d / "surface.pvd") if (d / "surface.pvd").is_file() else []
        if len(surfs) != len(vols):
            surfs = [None] * len(vols)
        return list(zip(surfs, vols, strict=True))
    raise CutfemError(f"{d}: not a cutfem output directory (no summary.json or volume.pvd)")


def load_frame(directory: str | os.PathLike, frame: int = -1):
    """The deformed material surface of one frame as a ``pyvista.PolyData``.

    Parameters
    ----------
    directory
        An output directory of ``cutfem run``.
    frame
        Frame number; negative numbers count from the end (default: the last frame).
    """
    import pyvista as pv

    d = Path(directory)
    files = frame_files(d)
    if not files:
        raise CutfemError(f"{d}: the output has no frames")
    try:
        surf, vol = files[frame]
    except IndexError:
        raise CutfemError(f"{d}: frame {frame} does not exist (there are {len(files)})") \
            from None
    if surf is not None and (d / surf).is_file():
        return pv.read(d / surf)
    if vol.endswith(".xdmf"):                # output.format = "xdmf": one file, all frames
        grid = read_frame(d / vol, range(len(files))[frame])
    else:
        grid = pv.read(d / vol)
    if "displacement" in grid.point_data:
        grid = grid.warp_by_vector("displacement", factor=1.0)
    return _boundary(grid)


def _boundary(grid):
    """The boundary surface of a volume grid, naming pyvista's algorithm so that newer
    versions do not warn about a changing default."""
    import inspect

    if "algorithm" in inspect.signature(grid.extract_surface).parameters:
        return grid.extract_surface(algorithm="dataset_surface")
    return grid.extract_surface()


def quiet_vtk() -> None:
    """Keep VTK's warnings (e.g. "bad X server connection" when headless) off stderr."""
    try:
        from vtkmodules.vtkCommonCore import vtkLogger, vtkObject

        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
        vtkObject.GlobalWarningDisplayOff()
    except (ImportError, AttributeError):  # pragma: no cover - other VTK builds
        pass


def render(directory: str | os.PathLike, out: str | os.PathLike, color: str = "piece",
           frame: int = -1, size: Sequence[int] = (1024, 768),
           view: Sequence[float] | None = None, up: Sequence[float] = (0.0, 0.0, 1.0)) -> Path:
    """Draw the deformed material surface of a run's frame into a picture file.

    Parameters
    ----------
    directory
        Output directory of ``cutfem run``.
    out
        Picture file: a suffix of :data:`PICTURE_SUFFIXES`, or none (then ``.png`` is added);
        the parent directory is created.
    color : ``"piece"`` or ``"displacement"``
        Colour by piece label (a qualitative colour per piece, cycling through 20 colours) or
        by the magnitude of the displacement (with a colour bar).
    frame
        Frame number; negative counts from the end (default: the last).
    size
        Picture width and height in pixels.
    view
        Direction from which the camera looks at the object (default: an isometric view; from
        above for a flat result).
    up
        The direction that is up in the picture (with ``view``).

    Returns
    -------
    pathlib.Path
        The picture file written (``out``, with ``.png`` added when it had no suffix).
    """
    import pyvista as pv

    if color not in COLORS:
        raise CutfemError(f"render: color must be one of {COLORS}, got {color!r}")
    picture = picture_path(out)
    mesh = load_frame(directory, frame)
    if mesh.n_cells == 0:
        raise CutfemError(f"{directory}: the material surface of the frame is empty")
    pv.OFF_SCREEN = True
    quiet_vtk()
    plotter = pv.Plotter(off_screen=True, window_size=[int(size[0]), int(size[1])])
    plotter.set_background("white")
    if color == "piece":
        if "piece" not in mesh.cell_data:
            raise CutfemError(f"{directory}: the frame has no 'piece' array (output.fields)")
        piece = np.asarray(mesh.cell_data["piece"], dtype=np.int64)
        # scramble labels so neighbouring pieces (consecutive labels) get unlike colours
        mesh.cell_data["piece colour"] = (piece * 7) % 20
        plotter.add_mesh(mesh, scalars="piece colour", cmap="tab20", clim=[0, 19],
                         show_scalar_bar=False, smooth_shading=False)
        n = len(np.unique(piece))
        title = f"{n} piece{'s' if n != 1 else ''}"
    else:
        if "displacement" not in mesh.point_data:
            raise CutfemError(f"{directory}: the frame has no 'displacement' array")
        mesh.point_data["|displacement|"] = np.linalg.norm(mesh.point_data["displacement"],
                                                           axis=1)
        plotter.add_mesh(mesh, scalars="|displacement|", cmap="viridis",
                         scalar_bar_args={"title": "|displacement|", "color": "black"})
        title = "displacement magnitude"
    plotter.add_text(f"{Path(directory).name}: {title}", font_size=10, color="black")
    if view is None and np.ptp(np.asarray(mesh.points)[:, 2]) == 0:
        plotter.view_xy()                              # a flat (2D) result: from above
    elif view is None:
        plotter.view_isometric()
    else:
        c = np.asarray(mesh.center)
        dist = 2.5 * max(mesh.length, 1e-300)
        v = np.asarray(view, float)
        plotter.camera_position = [tuple(c + dist * v / np.linalg.norm(v)), tuple(c),
                                   tuple(float(x) for x in up)]
    plotter.reset_camera()
    make_parent_dir(picture, "picture")
    plotter.screenshot(str(picture))
    plotter.close()
    return picture
