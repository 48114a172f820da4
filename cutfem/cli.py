"""The ``cutfem`` command line.

Exit status 0 on success, 2 on bad input with a one-line message on stderr (never a traceback
for a user error), 1 for an unexpected internal failure.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .errors import CutfemError


def _cmd_cut(args) -> int:
    import meshio

    from .embedded import EmbeddedMesh
    from .examples import example
    from .io.atomic import atomic_output_dir
    from .io.summary import write_summary
    from .mesh import read_mesh

    if args.example:
        mesh, surface = example(args.example)
    else:
        if not args.mesh or not args.surface:
            raise CutfemError("cut: give MESH and SURFACE, or --example NAME")
        mesh = read_mesh(args.mesh)
        if not Path(args.surface).is_file():
            raise CutfemError(f"{args.surface}: no such surface file")
        try:
            surface = meshio.read(args.surface)
        except (Exception, SystemExit) as exc:
            raise CutfemError(f"{args.surface}: cannot be read as a surface ({exc})") from None
    t0 = time.perf_counter()
    emb = EmbeddedMesh(mesh)
    emb = emb.carve(surface) if args.carve else emb.cut(surface)
    elapsed = time.perf_counter() - t0
    Path(args.out).absolute().parent.mkdir(parents=True, exist_ok=True)
    with atomic_output_dir(args.out) as tmp:
        emb.save(Path(tmp) / "volume.vtu")
        summary = {"elements": emb.n_elements, "nodes": emb.n_nodes, "pieces": emb.n_pieces,
                   "original_tetrahedra": int(emb.base_mesh.t.shape[1]),
                   "cut_tetrahedra": len(emb.cut_tetrahedra()), "cut_seconds": elapsed}
        write_summary(Path(tmp) / "summary.json", summary)
    if not args.quiet:
        print(json.dumps(summary))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cutfem", description="Cut tetrahedral meshes with "
                                "triangle surfaces and simulate the result.")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("cut", help="cut (or carve) a mesh with a surface and write VTK files")
    c.add_argument("mesh", nargs="?", help="tetrahedral mesh file (any format meshio reads)")
    c.add_argument("surface", nargs="?", help="triangle surface file")
    c.add_argument("--out", required=True, help="output directory")
    c.add_argument("--carve", action="store_true", help="keep only the material inside the "
                   "(closed) surface instead of cutting along it")
    c.add_argument("--example", help="use a built-in example instead of files (fig4)")
    c.add_argument("--quiet", action="store_true", help="print nothing on success")
    c.set_defaults(func=_cmd_cut)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except CutfemError as exc:
        print(f"cutfem: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
