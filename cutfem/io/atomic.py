"""Atomic writing of files and of whole output directories.

A reader (ParaView, a test, a second process) never sees a half-written file: every file is
written to a temporary name in the same directory, flushed to disk with ``fsync`` and moved over
its final name with :func:`os.replace`, which is atomic on POSIX and Windows when source and
target are on the same file system. An output directory is built the same way: in a sibling
temporary directory that replaces the target only once everything in it has been written.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

from ..errors import CutfemError

#: Name of the marker file that identifies a directory written by :func:`atomic_output_dir`.
MARKER = ".cutfem-output"


class OutputError(CutfemError, ValueError):
    """An output cannot be written (bad array shapes, non-finite summary values, bad target)."""


def _fsync_dir(directory: Path) -> None:
    """Flush a directory entry to disk (a no-op where directories cannot be opened)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def temp_path(path: str | os.PathLike, suffix: str | None = None) -> Path:
    """Create an empty temporary file next to ``path`` and return its name.

    Parameters
    ----------
    path
        The final name of the file.
    suffix
        Ending of the temporary name (writers such as meshio choose the format from it);
        default: the suffix of ``path``.
    """
    path = Path(path)
    suffix = path.suffix if suffix is None else suffix
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}", dir=_parent(path))
    os.close(fd)
    os.chmod(name, 0o666 & ~_umask())
    return Path(name)


def _parent(path: Path) -> Path:
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{path}: directory {parent} does not exist")
    return parent


def make_parent_dir(path: str | os.PathLike, what: str = "output") -> Path:
    """Create the parent directory of ``path`` (and its parents); return it.

    Raises
    ------
    OutputError
        When it cannot be created (a file is in the way, no permission), naming ``what``
        (for example ``"--out"``), the path and the reason.
    """
    parent = Path(path).absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        blocker = next((p for p in [parent, *parent.parents] if p.exists() and not p.is_dir()),
                       parent)
        raise OutputError(f"{what} {path}: cannot create the directory {parent}: {blocker} "
                          "is a file, not a directory") from None
    except OSError as exc:
        raise OutputError(f"{what} {path}: cannot create the directory {parent}: "
                          f"{exc.strerror or exc}") from None
    return parent


def commit(tmp: str | os.PathLike, path: str | os.PathLike) -> Path:
    """Flush ``tmp`` to disk and move it over ``path`` atomically."""
    tmp, path = Path(tmp), Path(path)
    _fsync_file(tmp)
    os.replace(tmp, path)
    _fsync_dir(_parent(path))
    return path


def write_with(path: str | os.PathLike, writer: Callable[[Path], object],
               suffix: str | None = None) -> Path:
    """Run ``writer(tmp_name)`` and move the file it wrote to ``path`` atomically.

    If ``writer`` raises, the temporary file is removed and ``path`` is left untouched.
    """
    path = Path(path)
    tmp = temp_path(path, suffix)
    try:
        writer(tmp)
        return commit(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w",
                encoding: str | None = "utf-8") -> Iterator[IO]:
    """Open a temporary file for writing; on success it replaces ``path`` atomically.

    Examples
    --------
    >>> with atomic_open("out.txt") as f:  # doctest: +SKIP
    ...     f.write("hello")
    """
    if "r" in mode or "a" in mode or "+" in mode:
        raise ValueError(f"atomic_open writes whole files; mode {mode!r} is not supported")
    path = Path(path)
    tmp = temp_path(path)
    try:
        kwargs = {} if "b" in mode else {"encoding": encoding}
        with open(tmp, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(_parent(path))
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_open(path, "w") as f:
        f.write(text)
    return Path(path)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb", encoding=None) as f:
        f.write(data)
    return Path(path)


def _check_replaceable(target: Path, require_marker: bool) -> None:
    if not target.exists() and not target.is_symlink():
        return
    if target.is_symlink() or not target.is_dir():
        raise OutputError(f"{target}: exists and is not a directory; refusing to replace it")
    if require_marker and any(target.iterdir()) and not (target / MARKER).exists():
        raise OutputError(
            f"{target}: exists, is not empty and was not written by cutfem (no {MARKER} "
            "file); refusing to replace it; choose another output directory or empty it")


@contextlib.contextmanager
def atomic_output_dir(path: str | os.PathLike, require_marker: bool = True) -> Iterator[Path]:
    """Build an output directory in a sibling temporary directory, then move it into place.

    Everything is written into the yielded temporary directory. When the ``with`` block ends
    normally, the temporary directory replaces ``path`` (an existing ``path`` is renamed away,
    the new directory renamed in, the old one deleted). When the block raises, the temporary
    directory is deleted and ``path`` keeps its previous contents: a failed run never leaves a
    half-written output directory.

    Parameters
    ----------
    path
        The output directory. Its parent must exist.
    require_marker
        Refuse to replace an existing non-empty directory that has no ``.cutfem-output``
        marker file (one that cutfem did not write), so that ``--out ~`` cannot wipe a home
        directory. The new directory always gets the marker.

    Raises
    ------
    OutputError
        If ``path`` exists and may not be replaced (checked before anything is written).
    """
    target = Path(path)
    parent = _parent(target)
    _check_replaceable(target, require_marker)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent))
    try:
        yield tmp
        (tmp / MARKER).write_text("written by cutfem; this directory is replaced on re-runs\n")
        _swap_into_place(tmp, target, require_marker)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _swap_into_place(tmp: Path, target: Path, require_marker: bool) -> None:
    """Move ``tmp`` to ``target``, replacing an existing ``target`` directory."""
    os.chmod(tmp, 0o777 & ~_umask())
    _check_replaceable(target, require_marker)
    if not target.exists():
        os.replace(tmp, target)
        _fsync_dir(target.parent if str(target.parent) else Path("."))
        return
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=tmp.parent))
    os.replace(target, old / "dir")
    try:
        os.replace(tmp, target)
    except BaseException:
        os.replace(old / "dir", target)
        shutil.rmtree(old, ignore_errors=True)
        raise
    _fsync_dir(tmp.parent)
    shutil.rmtree(old, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
