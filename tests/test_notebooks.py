"""Every notebook is a teaching lab: it must run top to bottom without an error."""

import pytest

from conftest import NOTEBOOKS


def test_there_are_eight_labs():
    assert [p.stem[:2] for p in NOTEBOOKS] == ["01", "02", "03", "04", "05", "06", "07", "08"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_each_lab_opens_with_objectives_prerequisites_and_time_and_has_one_parameters_cell(path):
    import nbformat

    nb = nbformat.read(path, as_version=4)
    opening = nb.cells[0].source
    for part in ("**Learning objectives.**", "**Prerequisites.**", "**Time.**"):
        assert part in opening, (path.stem, part)
    tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1 and tagged[0].cell_type == "code", path.stem
    # the parameters are plain assignments a student edits (and papermill can override)
    import ast
    assert all(isinstance(node, ast.Assign) for node in ast.parse(tagged[0].source).body), tagged[0].source


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, executed_notebook):
    # no wall-clock assertion: a loaded machine took 62-146 s for labs 04-06 (their times are measured
    # by benchmarks/bench_labs.py, not asserted)
    nb, _ = executed_notebook(path)
    assert nb.cells[0].cell_type == "markdown" and nb.cells[0].source.startswith("# Lab")
    # a student sees no warning or error text (each expected warning is handled, and said, in the cell)
    stderr = [out["text"][:120] for c in nb.cells if c.cell_type == "code" for out in c.outputs
              if out.get("name") == "stderr"]
    assert not stderr, stderr
    # the exercises' answers are checked by the lab's last cell (hidden on the site), and it ran
    last = nb.cells[-1]
    assert "remove-cell" in last.metadata.get("tags", []) and "assert " in last.source
    assert any("answers checked" in out.get("text", "") for out in last.outputs)
    # the labs teach with pictures
    images = sum("image/png" in out.get("data", {}) for c in nb.cells if c.cell_type == "code" for out in c.outputs)
    assert images >= 3
