"""Python's cyclic garbage collector held off around the large steps of a cut.

A large cut, carve or mesh construction makes millions of small, long-lived objects (exact
integers, tuples, sets of glued pairs, states) and almost no reference cycles. Every so many
allocations the collector runs, and its full passes walk the whole heap (about 0.1 s each at 1M
elements, a tenth of a large carve) and find nothing. Reference counting frees the objects as
usual; cycles made in the block are collected after it.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def collector_paused() -> Iterator[None]:
    """The cyclic garbage collector off for the block, then as it was."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()
