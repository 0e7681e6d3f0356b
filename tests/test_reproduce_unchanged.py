"""The numbers of ``reproduce`` do not change with the code's layout.

``tests/data/reproduce_quick_trials10.json`` is the ``results.json`` of
``reproduce --quick --trials 10`` written by the code *before* the redesign into
law objects and a layout by role (timings, the Python version and the figure list
removed). The same run today must give the same numbers: strings and booleans
exactly, floats to the tolerance the computation guarantees on any machine (see ``tolerance``); keys
and claims added since are allowed.

The tolerances were found by running the code of the stored copy on a second machine (another BLAS
kernel): every number that moved beyond 1e-6 comes from one of three places, and only those get a
wider tolerance.

* The design (70) of Case 3 (ERRATA A9: its minimum is approached, not attained; the design says so
  in its ``warnings``). Its level agrees to 3e-9, its gains only to 2.5e-6: the back-off point is
  where the solver stops near the infimum. Every number computed from its gains moves with them, and
  the simulations of its loops that grow (kappa = +0.5) amplify that to 3.4e-4: 1e-3.
* (14) as printed (ERRATA A1) has no minimum at all; its value is wherever the solver stops: 1e-3.
* The certificates' eigenvalues and margins are properties of the point the solver returns, not of
  the problem (7.7e-4 on Case 3's (70)): 1e-2.

Everything else: 1e-6 (an H-infinity norm computed iteratively, levels to the solver's tolerance).
"""

import copy
import json
import math
from pathlib import Path

import pytest


REFERENCE = Path(__file__).parent / "data" / "reproduce_quick_trials10.json"

# one worker for the two modules of the quick reproduction: it is a session fixture, which each worker would run
pytestmark = pytest.mark.xdist_group("reproduce")


#: the designs whose minimum is approached, not attained (their ``warnings`` say so; ERRATA A9)
APPROACHED = ("case3/direct",)


def tolerance(path: str) -> float:
    """The relative tolerance of the number at ``path`` across machines (see the module)."""
    if "['certificate']" in path:
        return 1e-2
    if "as_printed" in path or any(f"'{key}" in path for key in APPROACHED):
        return 1e-3
    return 1e-6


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
        assert isinstance(a, (int, float)) and math.isclose(a, b, rel_tol=tolerance(path), abs_tol=1e-12), \
            f"{path}: {a!r} != {b!r} (relative tolerance {tolerance(path):g})"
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
    reference["designs"]["inner/robust"]["gamma_c"] *= 1 + 1e-5
    with pytest.raises(AssertionError, match="gamma_c"):
        _compare(results, reference)
    reference = json.loads(REFERENCE.read_text())
    reference["designs"]["case3/direct"]["gamma"] *= 1 + 2e-3
    with pytest.raises(AssertionError, match="gamma"):
        _compare(results, reference)


def test_the_approached_designs_are_the_ones_that_warn():
    # the wider tolerance is for exactly the designs that say their minimum was only approached
    reference = json.loads(REFERENCE.read_text())
    warned = {k for k, d in reference["designs"].items()
              if isinstance(d, dict) and any("not attained" in w for w in d.get("warnings", []))}
    assert warned == set(APPROACHED)


BISECTION = Path(__file__).parent / "data" / "radii_bisection_quick.json"


def test_radii_lie_in_the_brackets_of_the_bisections_they_replace(quick_reproduction):
    # one SDP per radius replaced bisections: a certified radius is now within tol below the optimum,
    # which lies in the old bracket [r, r / (1 - tol)]; a destabilising radius is an upper bound that
    # the ray search can only tighten, within the old [r (1 - tol), r]
    _, _, now = quick_reproduction
    old = json.loads(BISECTION.read_text())
    for table, keys in (("certified", ("delay_free_radius", "causal_radius", "stabilisability_radius",
                                       "destabilising_radius")),
                        ("radius_map", ("stabilisability_radius", "predictor_radius", "augmented_radius"))):
        tol = old[table]["tolerance"]
        assert len(now[table]["rows"]) == len(old[table]["rows"])
        for new, ref in zip(now[table]["rows"], old[table]["rows"]):
            for key in keys:
                if ref[key] is not None:
                    assert ref[key] * (1 - tol) <= new[key] <= ref[key] / (1 - tol), (table, key, new, ref)
