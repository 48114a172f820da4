"""The two pictures of docs/blade-fracture.md's Fig. 10 section: the incision with and without
springs across it.

Run from anywhere: ``python docs/examples/fig10_pictures.py [OUT_DIR]`` (default: a temporary
directory for the runs). Writes ``docs/images/fig10_closed.png`` (the scene as given, springs
holding the lips) and ``docs/images/fig10_open.png`` (the same scene without the springs), both
coloured by the displacement and seen from the side of the mouth (+x) with y up, and prints the
opening of the lips (the y-distance the two lip probes moved apart) of each run.
"""

from __future__ import annotations

import copy
import sys
import tempfile
from pathlib import Path

from cutfem import Scene
from cutfem.render import render
from cutfem.scene import scene_to_dict

HERE = Path(__file__).resolve().parent
IMAGES = HERE.parent / "images"
VIEW, UP = (1.0, 0.25, 0.3), (0.0, 1.0, 0.0)


def opening(summary: dict) -> float:
    p = summary["probes"]
    return p["upper-lip"]["displacement"][1] - p["lower-lip"]["displacement"][1]


def main(out: Path) -> dict:
    spec = Scene.from_toml(HERE / "fig10_head.toml").spec
    with_springs = scene_to_dict(spec)
    without = copy.deepcopy(with_springs)
    without["load"] = [ld for ld in without["load"] if ld["kind"] != "spring"]
    gaps = {}
    for name, scene in (("closed", with_springs), ("open", without)):
        result = Scene(copy.deepcopy(scene), base_dir=HERE).run(out=out / name, progress="quiet")
        gaps[name] = opening(result.summary)
        render(out / name, IMAGES / f"fig10_{name}.png", color="displacement", view=VIEW, up=UP,
               size=(800, 600))
        print(f"fig10_{name}.png: lips opened by {gaps[name]:.4f}")
    return gaps


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp))
