"""Output files: VTU/VTP/PVD for ParaView and ``summary.json``, all written atomically.

See ``docs/outputs.md`` for the contents of an output directory.
"""

from .atomic import (
    MARKER,
    OutputError,
    atomic_open,
    atomic_output_dir,
    write_bytes,
    write_text,
    write_with,
)
from .summary import read_summary, to_jsonable, write_summary
from .vtk import VOIGT, frame_name, write_lines, write_pvd, write_surface, write_volume

__all__ = [
    "MARKER", "OutputError", "VOIGT", "atomic_open", "atomic_output_dir", "frame_name",
    "read_summary", "to_jsonable", "write_bytes", "write_pvd", "write_summary",
    "write_lines", "write_surface", "write_text", "write_volume", "write_with",
]
