"""The Benchmarks section of the report and the bench result writer
(cutfem.validation.bench._results).

Synthetic result files in a temporary folder: the section shows every table and target with its
met status, the fitted exponent equals an independent ``np.polyfit`` on the logs, the plots are
embedded, and malformed / old-format files are listed instead of crashing the report.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest

from cutfem.validation.bench import _results
from cutfem.validation.bench_section import bench_section, fmt, load

PNG = b"\x89PNG\r\n\x1a\n"
N = np.array([1000, 8000, 27000, 64000, 125000])
T = 2e-5 * N ** 1.13 * np.array([1.0, 1.07, 0.95, 1.02, 0.99])       # noisy power law


def _doc(bench, rows, columns, targets=(), scaling=()):
    return {"bench": bench, "title": f"title of {bench}", "command": f"python {bench}.py --x",
            "date": "2026-01-02T03:04:05", "machine": {"machine": "x86_64", "cores": 8},
            "columns": columns, "rows": rows, "targets": list(targets), "scaling": list(scaling)}


@pytest.fixture
def folder(tmp_path):
    d = tmp_path / "bench"
    d.mkdir()
    rows = [{"tets": int(n), "cpu_s": float(t), "rate": float(n / t)}
            for n, t in zip(N, T, strict=True)]
    scal = {"x": "tets", "y": "cpu_s", "label": "CPU time vs size", "exponent": 1.1}
    targets = [{"what": "1e5 tets in under 10 s", "target": "< 10 s", "measured": 3.2,
                "met": True},
               {"what": "linear scaling", "target": "exponent <= 1.05", "measured": "1.13",
                "met": False}]
    (d / "bench_alpha.json").write_text(json.dumps(_doc(
        "bench_alpha", rows, [["tets", "tetrahedra"], ["cpu_s", "CPU s"], ["rate", "tets/s"]],
        targets, [scal])))
    rows_b = [{"dofs": 10 ** k, "solve_s": 0.003 * (10 ** k) ** 0.8, "its": 10 + k}
              for k in range(3, 6)]
    (d / "bench_beta.json").write_text(json.dumps(_doc(
        "bench_beta", rows_b, [["dofs", "DOFs"], ["its", "CG its"], ["solve_s", "solve s"]],
        [{"what": "CG its bounded", "target": "< 50", "measured": 15, "met": True}],
        [{"x": "dofs", "y": "solve_s", "label": "solve", "exponent": 0.8}])))
    (d / "bench_broken.json").write_text('{"rows": [1, 2')                # truncated
    (d / "bench_old.json").write_text(json.dumps([{"tets": 1, "median_s": 0.1}]))
    (d / "bench_alpha.py").write_text("")
    (d / "bench_gamma.py").write_text("")                                # never run
    return d


def test_section_tables_targets_exponent(folder, tmp_path):
    out = tmp_path / "out"
    h, m = bench_section(out, folder)
    # tables: every column label in order, values formatted
    assert re.search(r"<th>tetrahedra</th><th>CPU s</th><th>tets/s</th>", h)
    assert "| tetrahedra | CPU s | tets/s |" in m
    assert "| DOFs | CG its | solve s |" in m
    assert "<td>125000</td>" in h
    # targets: every row with its status; met green, not met red
    for text, status, cls in [("1e5 tets in under 10 s", "met", "met"),
                              ("linear scaling", "NOT met", "fail"),
                              ("CG its bounded", "met", "met")]:
        row = re.search(rf'<tr class="{cls}"><td>{re.escape(text)}</td>.*?</tr>', h)
        assert row and f"<td>{status}</td>" in row.group(0), text
        assert text in m
    assert "**NOT met**" in m
    assert "targets: 2 met, 1 not met" in m
    # machine, date, command
    assert "2026-01-02T03:04:05" in h and "cores 8" in h
    assert "<code>python bench_alpha.py --x</code>" in h and "`python bench_beta.py --x`" in m
    # the fitted exponent equals an independent polyfit on the logs (not the stored 1.1)
    p = np.polyfit(np.log(N), np.log(T), 1)[0]
    shown = re.search(r"\| CPU time vs size \| tetrahedra \| CPU s \| 5 \| ([-\d.]+) \| 1.100 \|",
                      m)
    assert shown and abs(float(shown.group(1)) - p) < 5e-4
    assert f"{p:.3f}" in h
    assert abs(_results.fit_exponent(N, T) - p) < 1e-12
    shown_b = re.search(r"\| solve \| DOFs \| solve s \| 3 \| ([-\d.]+) \|", m)
    assert shown_b and abs(float(shown_b.group(1)) - 0.8) < 5e-4


def test_section_plots_embedded(folder, tmp_path):
    out = tmp_path / "out"
    h, m = bench_section(out, folder)
    imgs = re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", h)
    assert len(imgs) == 2
    assert all(base64.b64decode(b).startswith(PNG) for b in imgs)
    pngs = sorted((out / "bench").glob("*.png"))
    assert len(pngs) == 2
    for p in pngs:
        assert f"(bench/{p.name})" in m


def test_section_malformed_and_old_files_listed(folder, tmp_path):
    good, bad = load(folder)
    assert [b.name for b in good] == ["bench_alpha", "bench_beta"]
    assert sorted(r.path.name for r in bad) == ["bench_broken.json", "bench_old.json"]
    h, m = bench_section(tmp_path / "out", folder)
    for stem in ("bench_broken", "bench_old"):
        msg = f"{stem}.json: not in the benchmark format, rerun python validation/bench/{stem}.py"
        assert msg in h and msg in m
    assert "bench_gamma.py" in m                              # script without results


def test_section_survives_bad_content(tmp_path):
    d = tmp_path / "b"
    d.mkdir()
    doc = _doc("bench_odd", [{"n": 1, "t": "slow"}, {"n": 2}],
               [["n", "n"], ["t", "t"], ["missing", "never there"]],
               [{"what": "no status"}],
               [{"x": "n", "y": "t"}, {"x": "nope", "y": "nada", "label": "absent"},
                {"x": "n", "y": "n", "label": "one point"}])
    doc["rows"].append({"n": 3, "t": 5.0})
    (d / "bench_odd.json").write_text(json.dumps(doc))
    (d / "bench_bin.json").write_bytes(b"\xff\xfe\x00garbage")
    (d / "bench_cols.json").write_text(json.dumps({"columns": 3, "rows": []}))
    h, m = bench_section(tmp_path / "out", d)
    assert "never there" in h and "not checked" in h
    assert "bench_bin.json: not in the benchmark format" in m
    assert "bench_cols.json: not in the benchmark format" in m


def test_section_empty_folder(tmp_path):
    d = tmp_path / "empty"
    d.mkdir()
    h, m = bench_section(tmp_path / "out", d)
    assert "No benchmark results yet. Run the scripts:" in h and "No benchmark results yet" in m
    # the package's scripts are listed when the folder has none
    assert "python validation/bench/bench_cut_scaling.py" in m
    assert "<img" not in h


def test_fmt():
    assert fmt(None) == "-" and fmt(True) == "yes" and fmt(12) == "12"
    assert fmt(0.123456) == "0.1235" and fmt(1234.56) == "1235" and fmt(2.5e-5) == "2.500e-05"
    assert fmt(3.2e7) == "3.200e+07" and fmt([1, 2]) == "[1, 2]" and fmt(0.0) == "0"


# ---------------------------------------------------------------------------- _results
def test_fit_exponent():
    x = np.array([10.0, 20.0, 40.0, 80.0])
    y = 3.0 * x ** 1.5 * np.array([1.0, 1.1, 0.9, 1.05])
    assert _results.fit_exponent(x, y) == pytest.approx(np.polyfit(np.log(x), np.log(y), 1)[0])
    assert _results.fit_exponent(x, 2 * x ** 2) == pytest.approx(2.0)
    # non-positive and non-finite points are dropped; too few points -> None
    assert _results.fit_exponent([0, 1, 2, 4, np.nan], [5, 1, 2, 4, 1]) == pytest.approx(1.0)
    assert _results.fit_exponent([1.0], [2.0]) is None
    assert _results.fit_exponent([2.0, 2.0], [1.0, 3.0]) is None
    assert _results.fit_exponent([], []) is None
    s = _results.scaling([{"n": 1, "t": 1}, {"n": 10, "t": 100}], "n", "t", "lab")
    assert s == {"x": "n", "y": "t", "label": "lab", "exponent": pytest.approx(2.0)}


def test_write_round_trip_atomic(tmp_path):
    script = tmp_path / "bench_fake.py"
    script.write_text("# fake bench script\n")
    rows = [{"n": np.int64(8), "t": np.float64(0.5), "v": np.arange(3)},
            {"n": 64, "t": 4.0, "v": [1, 2]}]
    path = _results.write(str(script), title="fake", columns=[("n", "size"), ("t", "time s")],
                          rows=rows, targets=[{"what": "w", "target": "<1", "measured": 0.5,
                                               "met": True}],
                          scalings=[_results.scaling(rows, "n", "t", "time")],
                          extra={"note": "x"})
    assert path == tmp_path / "bench_fake.json"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench_fake.json", "bench_fake.py"]
    doc = json.loads(path.read_text())
    assert doc["bench"] == "bench_fake" and doc["title"] == "fake" and doc["note"] == "x"
    assert doc["command"].startswith("python validation/bench/bench_fake.py")
    assert doc["columns"] == [["n", "size"], ["t", "time s"]]
    assert doc["rows"] == [{"n": 8, "t": 0.5, "v": [0, 1, 2]}, {"n": 64, "t": 4.0, "v": [1, 2]}]
    assert doc["targets"][0]["met"] is True
    assert doc["scaling"][0]["exponent"] == pytest.approx(1.0)
    assert {"date", "machine"} <= doc.keys() and doc["machine"]["cores"]
    # the section reads what the writer wrote
    good, bad = load(tmp_path)
    assert [b.name for b in good] == ["bench_fake"] and not bad
    # a failed write leaves the previous file and no temporary file
    before = path.read_text()
    with pytest.raises(TypeError):
        _results.write(str(script), title="bad", columns=[("n", "n")], rows=[{"n": object()}])
    assert path.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench_fake.json", "bench_fake.py"]
    assert not list(Path(_results.__file__).parent.glob("bench_fake*"))
