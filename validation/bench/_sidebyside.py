"""Before / after measurements side by side: one case run in a fresh process against two trees.

A bench script that supports this has a worker mode (``--worker CASE ...``) that runs one case
with whatever ``cutfem`` is importable and prints one JSON line; :func:`side_by_side` runs that
worker with ``PYTHONPATH`` set to the baseline tree (the ``before`` column: commit 9e05139,
checked out read-only; ``CUTFEM_BASELINE`` overrides the path, ``--no-before`` skips it) and to
this tree, interleaved, best of ``repeat``. The worker's cases use only the public API that
both trees have. Both columns come from the same run of the script, so their ratio is
meaningful on a shared machine even where the absolute times are not.

Memory is the peak resident set of the worker process (``ru_maxrss``), imports included, and of
its largest child process when it forks workers.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

THIS_TREE = Path(__file__).resolve().parents[2]
BASELINE = Path(os.environ.get("CUTFEM_BASELINE", "/work/wt/baseline"))


def peak_mb() -> dict:
    """Peak resident memory of this process and of its largest child, in MiB."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return {"peak_mb": max(own, kids), "peak_self_mb": own}


def kernel_stats() -> dict:
    """The fraction of signs decided exactly (trees without the compiled kernel: none)."""
    try:
        from cutfem.geometry import filters
    except ImportError:
        return {}
    return filters.stats()


def reset_kernel_stats() -> None:
    try:
        from cutfem.geometry import filters
    except ImportError:
        return
    filters.reset_stats()


def emit(result: dict) -> None:
    """A worker's result: one JSON line on stdout (the last line is what is read)."""
    print(json.dumps({**result, **peak_mb(), **kernel_stats()}), flush=True)


def run_worker(script: str, args: list[str], tree: Path, timeout: float | None = None) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    if tree == THIS_TREE:
        env["CUTFEM_KERNEL"] = "compiled"          # fail, not fall back, if it is not built
    proc = subprocess.run([sys.executable, str(Path(script).resolve()), "--worker", *args],
                          env=env, capture_output=True, text=True, timeout=timeout,
                          cwd=str(Path(script).resolve().parent))
    if proc.returncode != 0:
        raise RuntimeError(f"{tree}: {script} --worker {' '.join(args)} failed:\n"
                           f"{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def side_by_side(script: str, args: list[str], *, repeat: int = 1, before: bool = True,
                 key: str = "wall_s", timeout: float | None = None) -> tuple[dict | None, dict]:
    """``(before, after)``: the worker's results on the baseline tree and on this one, the
    best of ``repeat`` interleaved runs by ``key`` (``before`` is None when skipped)."""
    best_b, best_a = None, None
    if before and not (BASELINE / "cutfem" / "__init__.py").exists():
        print(f"no baseline tree at {BASELINE} (set CUTFEM_BASELINE): no before column",
              file=sys.stderr)
        before = False
    for _ in range(repeat):
        if before:
            b = run_worker(script, args, BASELINE, timeout)
            best_b = b if best_b is None or b[key] < best_b[key] else best_b
        a = run_worker(script, args, THIS_TREE, timeout)
        best_a = a if best_a is None or a[key] < best_a[key] else best_a
    return best_b, best_a


def merge(before: dict | None, after: dict, keys=("wall_s",)) -> dict:
    """The after row with ``before_<key>`` and ``speedup_<key>`` for each key, and the peak
    memory of both."""
    row = dict(after)
    if before is not None:
        for k in keys:
            row[f"before_{k}"] = before[k]
            row[f"speedup_{k}"] = before[k] / after[k] if after[k] > 0 else None
        row["before_peak_mb"] = before["peak_mb"]
    return row


# The baseline tree (9e05139) had these only under private names; the workers must run there
# too, so they are looked up by name for it.
_OLD = {"states": "_states", "topology": "_base", "from_states": "_from_states"}


def _public(obj, name: str):
    return getattr(obj, name) if hasattr(obj, name) else getattr(obj, _OLD[name])


def states(emb) -> dict:
    """The cut states of a mesh (``states`` now, its private name in the baseline tree)."""
    return _public(emb, "states")


def from_states(emb):
    """The mesh rebuilt from its states (the public name now, the private one before)."""
    return _public(type(emb), "from_states")(_public(emb, "topology"), states(emb))


def n_tets(emb) -> int:
    """Tetrahedra of the original mesh."""
    return int(emb.base_mesh.t.shape[1])


def worker_argv(argv: list[str] | None) -> list[str] | None:
    """The worker's arguments when the script was started as a worker, else None."""
    argv = sys.argv[1:] if argv is None else argv
    return argv[1:] if argv and argv[0] == "--worker" else None
