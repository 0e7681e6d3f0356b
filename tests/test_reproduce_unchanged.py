"""The numbers of ``reproduce`` do not change with the code's layout.

``tests/data/reproduce_quick_trials10.json`` is the ``results.json`` of
``reproduce --quick --trials 10`` written by the code *before* the redesign into
law objects and a layout by role (timings, the Python version and the figure list
removed). The same run today must give the same numbers: strings and booleans
exactly, floats to 1e-9 relative; keys and claims added since are allowed (the only changes allowed are round-off, e.g. a
frozen-kappa grid now built in one place and rounded the same way everywhere).
"""

import copy
import json
import math
from pathlib import Path

import pytest


REFERENCE = Path(__file__).parent / "data" / "reproduce_quick_trials10.json"


def _compare(a, b, path="results"):
    # Everything the reference has must be there unchanged; later work may add keys and claims.
    if isinstance(b, dict):
        assert isinstance(a, dict) and set(b) <= set(a), f"{path}: keys {sorted(set(b) - set(a))} missing"
        for k in b:
            _compare(a[k], b[k], f"{path}[{k!r}]")
    elif path == "results['claims']":
        by_id = {c["id"]: c for c in a}
        for c in b:
            _compare(by_id.get(c["id"]), c, f"{path}[{c['id']!r}]")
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
def results(quick_reproduction):
    code, _, r = quick_reproduction
    assert code == 0
    r = copy.deepcopy(r)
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
