"""Progress reporting for long work (cutting, Newton steps, time steps).

A :class:`Progress` shows ``tqdm`` bars on standard error when that is a terminal and stays
silent otherwise (logs, pipes, CI): bars are disabled when ``sys.stderr`` is not a TTY or when
the environment variable ``CI`` is set (to anything but ``""``, ``"0"`` or ``"false"``).
Messages follow three levels:

* ``"quiet"``: nothing at all (no bars, no messages, no warnings);
* ``"normal"``: bars on a terminal, warnings on standard error, and the one-line result of a
  run on standard output;
* ``"verbose"``: also one line per stage on standard error (also when it is not a terminal).

Example
-------
>>> from cutfem.progress import Progress
>>> p = Progress("quiet")
>>> with p.bar(3, "steps") as bar:
...     for _ in range(3):
...         bar.update()
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from typing import Any, TextIO

LEVELS = ("quiet", "normal", "verbose")


def bars_allowed(stream: TextIO | None = None) -> bool:
    """True when progress bars may be drawn on ``stream`` (default: standard error).

    Bars need a terminal; they are also off when the ``CI`` environment variable is set.
    """
    ci = os.environ.get("CI", "")
    if ci and ci.lower() not in ("0", "false", "no"):
        return False
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class _NullBar:
    """A bar that shows nothing (same interface as the used part of ``tqdm``)."""

    n = 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def set_description_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass


class Progress:
    """Progress bars and stage messages at one verbosity level.

    Parameters
    ----------
    level : ``"quiet"``, ``"normal"`` or ``"verbose"``
    stream : file, optional
        Where bars and messages go (default: ``sys.stderr`` at the time of each call).
    bars : bool, optional
        Force bars on or off (default: :func:`bars_allowed`).
    """

    def __init__(self, level: str = "normal", stream: TextIO | None = None,
                 bars: bool | None = None):
        if level not in LEVELS:
            raise ValueError(f"progress level must be one of {LEVELS}, got {level!r}")
        self.level = level
        self._stream = stream
        self._bars = bars

    @property
    def stream(self) -> TextIO:
        return sys.stderr if self._stream is None else self._stream

    @property
    def show_bars(self) -> bool:
        """True when bars are drawn."""
        if self.level == "quiet":
            return False
        return bars_allowed(self.stream) if self._bars is None else bool(self._bars)

    @contextlib.contextmanager
    def bar(self, total: int | None, desc: str, unit: str = "it") -> Iterator[Any]:
        """A progress bar of ``total`` steps (a silent stand-in when bars are off)."""
        if not self.show_bars:
            yield _NullBar()
            return
        from tqdm.auto import tqdm

        b = tqdm(total=total, desc=desc, unit=unit, file=self.stream, leave=False,
                 dynamic_ncols=True)
        try:
            yield b
        finally:
            b.close()

    def message(self, text: str) -> None:
        """A stage message, shown only at level ``"verbose"``."""
        if self.level == "verbose":
            print(f"cutfem: {text}", file=self.stream, flush=True)

    def warning(self, text: str) -> None:
        """A warning (``cutfem: warning: ...``), shown at levels ``"normal"`` and
        ``"verbose"``."""
        if self.level != "quiet":
            print(f"cutfem: warning: {text}", file=self.stream, flush=True)


def as_progress(progress: Progress | str | bool | None) -> Progress:
    """A :class:`Progress` from a level name, a bool (True: normal, False: quiet) or None."""
    if isinstance(progress, Progress):
        return progress
    if progress is None or progress is True:
        return Progress("normal")
    if progress is False:
        return Progress("quiet")
    return Progress(str(progress))
