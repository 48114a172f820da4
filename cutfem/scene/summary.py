"""The record of a scene run: the contents of ``summary.json`` (documented in ``docs/outputs.md``).

:func:`run_summary` collects what a run did from the run's state: the validated scene echoed
back, the counts of the final mesh, the effects that were built, the solve with its Newton
history and solver timings, the applied cuts, the stage timings, the probes, the frames written
and the warnings. ``effects.blade`` and ``effects.fracture`` appear only when the scene has a
``[[blade]]`` or a ``[fracture]`` (:func:`cut_effects`).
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
        "effects": {**run.log.as_dict(), **cut_effects(run)},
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


def cut_effects(run) -> dict:
    """``effects.blade`` and ``effects.fracture`` of ``summary.json``, only when the scene has
    them: what they did and what it cost."""
    out, res = {}, run.cut_runs
    if run.blades:
        steps = [] if res is None else res.blade_steps
        out["blade"] = {
            "blades": len(run.blades), "steps": len(steps),
            "triangles_swept": int(sum(b.triangles for _, b in steps)),
            "tetrahedra_recut": int(sum(b.changed for _, b in steps)),
            "invariant_checks": int(0 if res is None else res.checks["blade"]),
            "invariant_seconds": float(0.0 if res is None else res.seconds["check"]),
            "seconds": float(0.0 if res is None else res.seconds["blade"])}
    if run.fracture is not None:
        evals = [] if res is None else res.fracture_steps
        cs = run.fracture.crack
        out["fracture"] = {
            "criterion": run.fracture.criterion,
            "initial_tetrahedra": int(sum(len(s.events) for s in run.seeds)),
            "events": int(sum(len(f.events) for _, f in evals)),
            "evaluations_that_cracked": len(evals),
            "cracked_tetrahedra": 0 if cs is None else len(cs.cells),
            "history": [[int(k), len(f.events)] for k, f in evals],
            "invariant_checks": int(0 if res is None else res.checks["fracture"]),
            "invariant_seconds": float(0.0 if res is None else res.seconds["check"]),
            "seconds": float(0.0 if res is None else res.seconds["fracture"]),
            "stress_seconds": float(0.0 if res is None else res.seconds["stress"])}
    return out
