"""The ``cutfem`` command line (``docs/cli.md``).

Subcommands: ``run`` (a scene file, see ``docs/scene.md``), ``render`` (a picture of a run's
output), ``cut`` (cut or carve a mesh with a surface and write VTK files), ``report`` (the
validation report), ``study`` (a parameter study, see ``docs/study.md``).

Exit status 0 on success, 2 on bad input, an input or output file that cannot be read or
written, a failed simulation or a run that does not fit in memory, with a one-line message on
stderr (never a traceback for a user error), 1 for an unexpected internal failure (one line;
``--verbose`` adds the traceback), 130 when interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from .errors import CutfemError
from .io.atomic import make_parent_dir


def _cmd_cut(args) -> int:
    from .cutting.embedded import EmbeddedMesh
    from .cutting.soup import read_surface
    from .examples import example
    from .io.atomic import atomic_output_dir
    from .io.summary import write_summary
    from .mesh_input import read_mesh

    make_parent_dir(args.out, "--out")                   # before the work, not after it
    if args.example:
        mesh, surface = example(args.example)
    else:
        if not args.mesh or not args.surface:
            raise CutfemError("cut: give MESH and SURFACE, or --example NAME")
        mesh = read_mesh(args.mesh, orient=args.orient)
        surface = read_surface(args.surface)
    t0 = time.perf_counter()
    emb = EmbeddedMesh(mesh)
    emb = emb.carve(surface) if args.carve else emb.cut(surface)
    elapsed = time.perf_counter() - t0
    with atomic_output_dir(args.out) as tmp:
        emb.save(Path(tmp) / "volume.vtu")
        summary = {"elements": emb.n_elements, "nodes": emb.n_nodes, "pieces": emb.n_pieces,
                   "original_tetrahedra": int(emb.base_mesh.t.shape[1]),
                   "cut_tetrahedra": len(emb.cut_tetrahedra()), "cut_seconds": elapsed}
        write_summary(Path(tmp) / "summary.json", summary)
    if not args.quiet:
        print(json.dumps(summary))
    return 0


def _progress(args):
    from .progress import Progress

    level = "quiet" if args.quiet else ("verbose" if args.verbose else "normal")
    return Progress(level)


def _cmd_run(args) -> int:
    from .scene import Scene

    scene = Scene.from_toml(args.scene)
    if args.format:                          # overrides the scene's output.format
        scene.spec = dataclasses.replace(
            scene.spec, output=dataclasses.replace(scene.spec.output, format=args.format))
    out = Path(args.out)
    make_parent_dir(args.out, "--out")
    progress = _progress(args)
    result = scene.run(out=out, progress=progress)
    if not args.quiet:
        s = result.summary
        c = s["counts"]
        conv = "converged" if s["solve"]["converged"] else "NOT converged"
        print(f"cutfem: wrote {out}: {len(s['frames'])} frame(s), {c['elements']} elements, "
              f"{c['nodes']} nodes, {c['pieces']} piece(s), {s['solve']['kind']} solve "
              f"{conv}, {s['timings']['total']:.1f} s")
    return 0


def _cmd_render(args) -> int:
    from .render import render

    make_parent_dir(args.out, "--out")
    path = render(args.dir, args.out, color=args.color, frame=args.frame,
                  size=(args.width, args.height))
    if not args.quiet:
        print(f"cutfem: wrote {path}")
    return 0


def _cmd_study(args) -> int:
    from .study import run_study

    scheduler = "serial" if args.serial else args.scheduler
    r = run_study(args.study, out=args.out, scheduler=scheduler, workers=args.workers,
                  progress=_progress(args))
    if not args.quiet:
        failed = f", {r.failed} failed (see the error column)" if r.failed else ""
        print(f"cutfem: wrote {r.out}: {len(r.rows)} variant(s){failed}; {r.computed} run on "
              f"{r.scheduler}, {r.cached} cached; {r.wall:.1f} s")
    return 0


def _cmd_report(args) -> int:
    from .validation.report import build_report

    scheduler = args.scheduler or ("local" if args.workers else "serial")
    path = build_report(args.out, quick=args.quick, progress=not args.quiet,
                        scheduler=scheduler, workers=args.workers)
    if not args.quiet:
        print(f"cutfem: wrote {path}")
    return 0


def _positive(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    from .version import __version__

    p = argparse.ArgumentParser(prog="cutfem", description="Cut tetrahedral meshes with "
                                "triangle surfaces and simulate the result.")
    p.add_argument("--version", action="version", version=f"cutfem {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("cut", help="cut (or carve) a mesh with a surface and write VTK files")
    c.add_argument("mesh", nargs="?", help="tetrahedral mesh file (any format meshio reads)")
    c.add_argument("surface", nargs="?", help="triangle surface file")
    c.add_argument("--out", required=True, help="output directory")
    c.add_argument("--carve", action="store_true", help="keep only the material inside the "
                   "(closed) surface instead of cutting along it")
    c.add_argument("--example", help="use a built-in example instead of files (fig4)")
    c.add_argument("--orient", action="store_true", help="reorder the nodes of inverted "
                   "tetrahedra of MESH (otherwise they are an error)")
    _quiet_verbose(c, "print nothing on success")
    c.set_defaults(func=_cmd_cut)

    r = sub.add_parser("run", help="run a scene file (docs/scene.md) and write its outputs")
    r.add_argument("scene", help="scene file (TOML)")
    r.add_argument("--out", required=True, help="output directory (replaced atomically)")
    r.add_argument("--format", choices=("vtk", "xdmf"), help="the volume series as VTU + PVD "
                   "files or as XDMF + HDF5 (default: the scene's output.format)")
    _quiet_verbose(r, "print nothing on success, no bars, no warnings",
                   "one line per stage on stderr")
    r.set_defaults(func=_cmd_run)

    d = sub.add_parser("render", help="picture of the deformed material surface of a run")
    d.add_argument("dir", help="output directory of `cutfem run`")
    d.add_argument("--out", required=True, help="picture file (.png)")
    d.add_argument("--color", choices=("piece", "displacement"), default="piece",
                   help="colour by piece label or by displacement magnitude (default: piece)")
    d.add_argument("--frame", type=int, default=-1,
                   help="frame number (default: the last one; negative counts from the end)")
    d.add_argument("--width", type=int, default=1024, help="picture width in pixels")
    d.add_argument("--height", type=int, default=768, help="picture height in pixels")
    _quiet_verbose(d, "print nothing on success")
    d.set_defaults(func=_cmd_render)

    v = sub.add_parser("report", help="run the validation cases and write the HTML report")
    v.add_argument("--out", required=True, help="output directory (report.html, report.md, "
                   "plots, VTK files of every case)")
    v.add_argument("--quick", action="store_true", help="fewer and smaller meshes (for CI)")
    _quiet_verbose(v, "print nothing on success, no bars")
    x = v.add_mutually_exclusive_group()
    x.add_argument("--workers", type=_positive, metavar="N", help="run the cases on a local "
                   "Dask cluster of N worker processes (default: serially, in this process)")
    x.add_argument("--scheduler", metavar="ADDRESS", help="run the cases on a running Dask "
                   "scheduler (tcp://host:8786)")
    v.set_defaults(func=_cmd_report)

    s = sub.add_parser("study", help="run a parameter study (docs/study.md): table and plots")
    s.add_argument("study", help="study file (TOML)")
    s.add_argument("--out", required=True, help="study directory (results, plots, the cache "
                   "of every variant; a rerun computes only what is missing)")
    w = s.add_mutually_exclusive_group()
    w.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    w.add_argument("--scheduler", metavar="ADDRESS", help="'local' (a local Dask cluster) or "
                   "the address of a running Dask scheduler (default: the study's run.scheduler)")
    s.add_argument("--workers", type=_positive, metavar="N", help="worker processes of the "
                   "local cluster (default: the study's run.workers, else one per core)")
    _quiet_verbose(s, "print nothing on success, no bars", "one line per variant on stderr")
    s.set_defaults(func=_cmd_study)
    return p


def _quiet_verbose(parser: argparse.ArgumentParser, quiet: str,
                   verbose: str = "the traceback of an internal error") -> None:
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--quiet", action="store_true", help=quiet)
    g.add_argument("--verbose", action="store_true", help=verbose)


def main(argv: list[str] | None = None) -> int:
    """Run the ``cutfem`` command with ``argv`` (default: ``sys.argv[1:]``); returns the status.

    0 on success, 2 for bad input, an unreadable or unwritable file, a failed simulation or
    too little memory (one line on stderr), 1 for an internal error, 130 when interrupted.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except CutfemError as exc:
        print(f"cutfem: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:                 # a file that cannot be read or written: not a bug
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"cutfem: error: {where}{exc.strerror or _one_line(exc)}", file=sys.stderr)
        return 2
    except MemoryError as exc:  # outside the estimated stages: a resource limit, not a bug
        from .resources import out_of_memory

        print(f"cutfem: error: {_one_line(out_of_memory(f'cutfem {args.command}', exc))}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cutfem: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal failure: one line, the traceback with --verbose
        if getattr(args, "verbose", False):
            import traceback

            traceback.print_exc()
        print(f"cutfem: internal error: {type(exc).__name__}: {_one_line(exc)} (please report "
              "it; --verbose shows the traceback)", file=sys.stderr)
        return 1


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
