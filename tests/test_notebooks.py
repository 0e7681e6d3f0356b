"""Every notebook is a teaching lab: it must run top to bottom without an error."""

import pytest

from conftest import NOTEBOOKS


def test_there_are_five_labs():
    assert [p.stem[:2] for p in NOTEBOOKS] == ["01", "02", "03", "04", "05"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, executed_notebook):
    nb, seconds = executed_notebook(path)
    assert nb.cells[0].cell_type == "markdown" and nb.cells[0].source.startswith("# Lab")
    assert seconds < 60
    # a student sees no warning or error text (each expected warning is handled, and said, in the cell)
    stderr = [out["text"][:120] for c in nb.cells if c.cell_type == "code" for out in c.outputs
              if out.get("name") == "stderr"]
    assert not stderr, stderr
    # the labs teach with pictures
    images = sum("image/png" in out.get("data", {}) for c in nb.cells if c.cell_type == "code" for out in c.outputs)
    assert images >= 3
