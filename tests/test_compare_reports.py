"""validation/compare_reports.py: tables are paired by section and header, so a section that only
one report has neither hides nor invents differences in the others."""

from cutfem.validation.compare_reports import differences

OLD = """# report

## Case A

| variant | rel. error |
|---|---|
| P1 | 1.000e-03 |

## Benchmarks

| bench | s |
|---|---|
| x | 1 |
"""


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_a_new_section_does_not_shift_the_pairing(tmp_path):
    new = OLD.replace("## Case A", "## Case B\n\n| variant | K_t |\n|---|---|\n| P2 | 2.97 |"
                      "\n\n## Case A")
    assert differences(_write(tmp_path, "a.md", OLD), _write(tmp_path, "b.md", new)) == []


def test_a_changed_cell_is_found(tmp_path):
    new = OLD.replace("1.000e-03", "1.100e-03")
    found = differences(_write(tmp_path, "a.md", OLD), _write(tmp_path, "b.md", new))
    assert [(f[1], f[2], f[3]) for f in found] == [("Case A", "rel. error", "P1")]
