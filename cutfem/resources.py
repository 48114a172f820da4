"""Memory limits: how much memory a step may use, and the refusal of a step that cannot fit.

The layers that allocate what a user can make large (box meshes, the embedded mesh, a problem and
its solve) estimate their memory before they allocate it and call :func:`require`, which raises
:class:`~cutfem.errors.ResourceError` with the estimate and the available memory when the
estimate exceeds it. So a scene asking for a mesh of 10^15 cells is an input error that takes
milliseconds, not a crash after minutes of swapping. :func:`building` turns a ``MemoryError``
that still happens (an estimate that was low) into the same error, naming what was being built.

The available memory is the smallest of

* ``MemAvailable`` of ``/proc/meminfo`` (what can be allocated without swapping; without
  ``/proc``, the free physical pages from ``os.sysconf``),
* the room left under the memory limit of the process's control group (cgroup v2
  ``memory.max`` or v1 ``memory.limit_in_bytes``, less the group's current use),
* the environment variable ``CUTFEM_MEMORY_LIMIT`` (bytes, or a number with a ``K``, ``M``,
  ``G`` or ``T`` suffix, powers of 1024), a ceiling lower than the machine's for each step.

Estimates are :class:`Footprint` values (the peak above what existed before a step, and what the
step keeps); :meth:`Footprint.then` chains the steps of a run. See docs/robustness.md.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError, ResourceError

#: Environment variable with a memory ceiling lower than the machine's.
LIMIT_VARIABLE = "CUTFEM_MEMORY_LIMIT"

_UNITS = {"": 1, "K": 1024, "M": 1024**2, "G": 1024**3, "T": 1024**4, "P": 1024**5}
#: cgroup v1 reports "no limit" as a value near 2^63 (rounded down to the page size).
_NO_LIMIT = 2**60


@dataclass(frozen=True)
class Footprint:
    """Memory of one step: ``peak`` bytes above what existed before it, ``retained`` bytes it
    keeps when it is done (both estimates)."""

    peak: int
    retained: int

    def then(self, later: Footprint) -> Footprint:
        """This step followed by ``later`` while this one's result is kept."""
        return Footprint(max(self.peak, self.retained + later.peak),
                         self.retained + later.retained)

    def __add__(self, other: Footprint) -> Footprint:
        """Both steps' memory at once (their peaks coincide)."""
        return Footprint(self.peak + other.peak, self.retained + other.retained)


def parse_size(text: str, where: str = LIMIT_VARIABLE) -> int:
    """Bytes from ``"123"``, ``"512K"``, ``"1.5G"``, ``"2GiB"`` (units are powers of 1024).

    Raises
    ------
    InputError
        If ``text`` is not a non-negative number with an optional unit.
    """
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([KMGTP]?)(?:i?B)?\s*",
                     str(text), flags=re.IGNORECASE)
    if m is None:
        raise InputError(f"{where}: expected a number of bytes with an optional K, M, G or T "
                         f"suffix (e.g. 512M, 2G), got {text!r}")
    value = float(m.group(1)) * _UNITS[m.group(2).upper()]
    if not math.isfinite(value):
        raise InputError(f"{where}: {text!r} is not a finite size")
    return int(value)


def format_bytes(n: float) -> str:
    """``n`` bytes in binary units with three significant digits (``"7.11 PiB"``)."""
    n = float(n)
    units = ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB", "ZiB", "YiB")
    for unit in units:
        if abs(n) < 1000 or unit == units[-1]:
            break
        n /= 1024
    if unit == "B":
        return f"{int(n)} B"
    return f"{n:.3g} {unit}" if abs(n) < 100 else f"{n:.0f} {unit}"


def format_count(n: float) -> str:
    """An element count for a message: ``"48000"``, or ``"1e15"`` / ``"6.4e7"`` when large."""
    n = float(n)
    if n < 1e6:
        return str(int(n))
    mantissa, exponent = f"{n:.2g}".split("e")
    return f"{mantissa}e{int(exponent)}"


def meminfo_available(meminfo: str | os.PathLike = "/proc/meminfo") -> int | None:
    """``MemAvailable`` of ``meminfo`` in bytes; without it, the free physical pages from
    ``os.sysconf``; None if neither is known."""
    try:
        with open(meminfo, encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text(encoding="ascii").strip()
    except OSError:
        return None
    if text == "max":
        return None
    try:
        value = int(text)
    except ValueError:
        return None
    return None if value >= _NO_LIMIT else value


def _reclaimable(stat: Path, key: str) -> int:
    """Inactive page cache of a control group (the kernel drops it before it refuses)."""
    try:
        for line in stat.read_text(encoding="ascii").splitlines():
            name, _, value = line.partition(" ")
            if name == key:
                return int(value)
    except (OSError, ValueError):
        pass
    return 0


def _own_cgroups(cgroup_file: Path) -> list[tuple[str, str]]:
    """(hierarchy, path) pairs from ``/proc/self/cgroup``: ``("v2", path)`` for the unified
    hierarchy, ``("v1", path)`` for the v1 memory controller."""
    try:
        lines = cgroup_file.read_text(encoding="ascii").splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        _, controllers, path = (line.split(":", 2) + ["", ""])[:3]
        if controllers == "":
            out.append(("v2", path))
        elif "memory" in controllers.split(","):
            out.append(("v1", path))
    return out


def cgroup_room(cgroup_file: str | os.PathLike = "/proc/self/cgroup",
                root: str | os.PathLike = "/sys/fs/cgroup") -> int | None:
    """Bytes left under the tightest memory limit of the process's control groups (v2
    ``memory.max`` less ``memory.current``, v1 ``memory.limit_in_bytes`` less
    ``memory.usage_in_bytes``, the inactive page cache counted as free), None without a limit.

    The group and each of its ancestors count (a limit anywhere above applies); inside a cgroup
    namespace the process's own path is not visible and the mount root is its group.
    """
    root = Path(root)
    rooms = []
    for kind, path in _own_cgroups(Path(cgroup_file)):
        base = root if kind == "v2" else root / "memory"
        names = (("memory.max", "memory.current", "inactive_file") if kind == "v2" else
                 ("memory.limit_in_bytes", "memory.usage_in_bytes", "total_inactive_file"))
        rel = Path(path.lstrip("/"))
        for d in [base / rel, *(base / p for p in rel.parents)]:
            limit = _read_int(d / names[0])
            if limit is None:
                continue
            used = (_read_int(d / names[1]) or 0) - _reclaimable(d / "memory.stat", names[2])
            rooms.append(max(0, limit - max(0, used)))
    return min(rooms) if rooms else None


#: Seconds for which the machine's figures (``MemAvailable``, the cgroup room) are reused: reading
#: the cgroup files costs about 0.4 ms, more than a small cut step's own work (a blade cuts every
#: few milliseconds), and a pre-flight estimate does not need fresher figures.
MACHINE_FIGURES_SECONDS = 1.0
_machine_figures: list = [-math.inf, None]          # [time read, figures]


def _machine_memory() -> list[tuple[int | None, str]]:
    """``[(MemAvailable, "available"), (cgroup room, "cgroup limit")]``, read at most once
    every :data:`MACHINE_FIGURES_SECONDS`."""
    now = time.monotonic()
    if now - _machine_figures[0] >= MACHINE_FIGURES_SECONDS:
        _machine_figures[:] = now, [(meminfo_available(), "available"),
                                    (cgroup_room(), "cgroup limit")]
    return list(_machine_figures[1])


def memory_limit() -> tuple[int | None, str]:
    """The memory a step may use, in bytes, and where the figure comes from.

    Returns
    -------
    (bytes or None, source)
        ``source`` is ``"available"`` (the machine's ``MemAvailable``), ``"cgroup limit"`` or
        ``CUTFEM_MEMORY_LIMIT``; None bytes when nothing is known (no check is made). The
        machine's figures are those of the last :data:`MACHINE_FIGURES_SECONDS`; the variable
        is read at every call.

    Raises
    ------
    InputError
        If ``CUTFEM_MEMORY_LIMIT`` is set but is not a size.
    """
    candidates = _machine_memory()
    env = os.environ.get(LIMIT_VARIABLE, "").strip()
    if env:
        candidates.append((parse_size(env), LIMIT_VARIABLE))
    known = [(b, s) for b, s in candidates if b is not None]
    if not known:
        return None, "unknown"
    return min(known, key=lambda c: c[0])


def available_memory() -> int | None:
    """Bytes a step may allocate now (see the module docstring); None if unknown."""
    return memory_limit()[0]


def require(nbytes: float, what: str) -> None:
    """Refuse to build ``what`` when its estimate of ``nbytes`` exceeds the available memory.

    Raises
    ------
    ResourceError
        With a message like "box mesh of 1e15 cells needs about 7.1 PiB; 20.1 GiB available".
    """
    limit, source = memory_limit()
    if limit is None or nbytes <= limit:
        return
    where = "available" if source == "available" else f"available ({source})"
    raise ResourceError(f"{what} needs about {format_bytes(nbytes)}; {format_bytes(limit)} "
                        f"{where}", needed=int(nbytes), available=int(limit), what=what)


def out_of_memory(what: str, exc: BaseException, nbytes: float | None = None) -> ResourceError:
    """The :class:`~cutfem.errors.ResourceError` for a ``MemoryError`` raised while building
    ``what`` (with numpy's own text, e.g. the size it could not allocate)."""
    limit, _ = memory_limit()
    have = "" if limit is None else f"; {format_bytes(limit)} available"
    detail = " ".join(str(exc).split()) or "MemoryError"
    return ResourceError(f"out of memory while building {what} ({detail}){have}",
                         needed=None if nbytes is None else int(nbytes), available=limit,
                         what=what)


@contextlib.contextmanager
def building(what: str, nbytes: float | None = None) -> Iterator[None]:
    """Check the estimate ``nbytes`` (if given) with :func:`require`, then run the block with a
    ``MemoryError`` reported as a :class:`~cutfem.errors.ResourceError` naming ``what``."""
    if nbytes is not None:
        require(nbytes, what)
    try:
        yield
    except ResourceError:
        raise
    except MemoryError as exc:
        raise out_of_memory(what, exc, nbytes) from None


@dataclass
class PeakMemory:
    """What :func:`measured_peak` found: ``peak`` bytes above the start of the block, and the
    ``method`` (``"rss"``: resident memory, everything the process touched; ``"tracemalloc"``:
    Python and numpy allocations only, where the high-water mark cannot be reset)."""

    peak: int = 0
    method: str = ""


def _status_bytes(key: str) -> int:
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    raise OSError(f"no {key} in /proc/self/status")


@contextlib.contextmanager
def measured_peak() -> Iterator[PeakMemory]:
    """Measure the peak memory of the block (how the estimates were fitted).

    On Linux the resident set's high-water mark is reset (``/proc/self/clear_refs``) and the
    peak is ``VmHWM`` at the end less ``VmRSS`` at the start; elsewhere ``tracemalloc``'s peak.
    """
    out = PeakMemory()
    try:
        with open("/proc/self/clear_refs", "w", encoding="ascii") as f:
            f.write("5")
        start = _status_bytes("VmRSS")
    except OSError:
        start = None
    if start is not None:
        yield out
        out.peak, out.method = max(0, _status_bytes("VmHWM") - start), "rss"
        return
    import tracemalloc

    tracemalloc.start()
    try:
        yield out
        out.peak, out.method = tracemalloc.get_traced_memory()[1], "tracemalloc"
    finally:
        tracemalloc.stop()
