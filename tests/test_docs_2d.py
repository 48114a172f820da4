"""Every Python snippet of docs/two-dimensional.md runs as written (in order, one namespace)."""

import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "two-dimensional.md"


def test_snippets_run(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) >= 4
    namespace: dict = {}
    for block in blocks:
        exec(compile(block.replace("/tmp/", f"{tmp_path}/"), str(DOC), "exec"), namespace)
    out = capsys.readouterr().out
    assert "128 584" in out
    assert "0.57485\n" in out                  # the 2D cantilever (Beam B)
    assert namespace["cut"].n_pieces == 1
    assert abs(namespace["cut"].material_volume.sum() - 1.0) < 1e-12
