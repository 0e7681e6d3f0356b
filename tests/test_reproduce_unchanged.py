"""The numbers of ``reproduce`` do not change with the code's layout.

``tests/data/reproduce_quick_trials10.json`` is the ``results.json`` of
``reproduce --quick --trials 10`` written by the code *before* the redesign into
law objects and a layout by role (timings, the Python version and the figure list
removed). The same run today must give the same numbers: strings and booleans
exactly, floats to 1e-9 relative (the only changes allowed are round-off, e.g. a
frozen-kappa grid now built in one place and rounded the same way everywhere).
"""

import json
import math
from pathlib import Path

import pytest

from ilc_control.__main__ import main

REFERENCE = Path(__file__).parent / "data" / "reproduce_quick_trials10.json"


def _compare(a, b, path="results"):
    if isinstance(b, dict):
        assert isinstance(a, dict) and set(a) == set(b), f"{path}: keys {sorted(set(a) ^ set(b))} differ"
        for k in b:
            _compare(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b)):
            _compare(x, y, f"{path}[{i}]")
    elif isinstance(b, float) and not isinstance(a, bool):
        assert isinstance(a, (int, float)) and math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12), \
            f"{path}: {a!r} != {b!r}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro_unchanged")
    assert main(["reproduce", "--quick", "--trials", "10", "--out", str(out), "--no-progress"]) == 0
    r = json.loads((out / "results.json").read_text())
    for key in ("timings_s", "elapsed_s", "figures"):
        r.pop(key)
    r["settings"].pop("python")
    return r


def test_reproduce_numbers_are_those_made_before_the_redesign(results):
    _compare(results, json.loads(REFERENCE.read_text()))


def test_the_comparison_can_fail(results):
    reference = json.loads(REFERENCE.read_text())
    reference["designs"]["case3/direct"]["gamma"] *= 1 + 1e-6
    with pytest.raises(AssertionError, match="gamma"):
        _compare(results, reference)
