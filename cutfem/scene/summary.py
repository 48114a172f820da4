"""The record of a scene run: the contents of ``summary.json`` (documented in ``docs/outputs.md``).

:func:`run_summary` collects what a run did from the run's state: the validated scene echoed
back, the counts of the final mesh, the effects that were built, the solve with its Newton
history and solver timings, the applied cuts, the stage timings, the probes, the frames written
and the warnings.
"""

from __future__ import annotations

import numpy as np

from .specs import scene_to_dict


def run_summary(run, total: float) -> dict:
    """The summary of ``run`` (a finished scene run), ``total`` its wall-clock seconds."""
    from ..version import __version__

    spec, emb, prob = run.spec, run.emb, run.problem
    probes = {}
    for p in spec.probe:
        h = run.probe_history[p.name]
        probes[p.name] = {"point": list(p.point), "displacement": h[-1][1:] if h else None,
                          "history": h}
    kind = "dynamic" if spec.dynamic else ("linear" if prob.is_linear else "newton")
    timings = {k: float(v) for k, v in run.stages.seconds.items()}
    timings["total"] = float(total)
    summary = {
        "cutfem_version": __version__,
        "scene": scene_to_dict(spec),
        "counts": {"elements": int(emb.n_elements), "nodes": int(emb.n_nodes),
                   "pieces": int(emb.n_pieces),
                   "original_elements": int(run.base_mesh.t.shape[1]),
                   "original_nodes": int(run.base_mesh.p.shape[1]),
                   "cut_elements": len(emb.cut_tetrahedra()), "dofs": int(prob.n_dofs),
                   "dropped_pieces": [int(d) for d in run.dropped]},
        "volume": {"material": float(np.sum(emb.material_volume)),
                   "pieces": np.bincount(emb.pieces, weights=emb.material_volume,
                                         minlength=emb.n_pieces).tolist()},
        "effects": run.log.as_dict(),
        "solve": {"kind": kind, "mass_matrix": bool(run.log.counts.get("mass")),
                  "newton_loop": bool(run.log.counts.get("newton")),
                  "steps": len(run.newton),
                  "converged": all(n["converged"] for n in run.newton),
                  "solver_timings": {k: float(v) for k, v in run.solver_timings.items()}},
        "cuts": run.cuts,
        "newton": run.newton,
        "timings": timings,
        "probes": probes,
        "frames": [] if run.frames is None else run.frames.entries,
        "warnings": list(run.warnings),
    }
    if run.estimate is not None:
        summary["error_estimate"] = run.estimate.summary()
    if run.adapt_levels:
        summary["adapt"] = {"levels": run.adapt_levels}
    if run.path is not None:
        summary["scene_file"] = str(run.path)
    return summary
