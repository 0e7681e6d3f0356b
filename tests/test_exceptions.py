"""One exception tree and one status vocabulary (ilc_control.exceptions): a caller catching "no solution"
does not catch "the answer failed its check", every status the package raises is one of ``ilc.Status``,
and the searches that ask "is there a certified point here?" still say no to a failed re-check."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.exceptions import NOT_CERTIFIED
from ilc_control.lmi import LMIProgram
from ilc_control.lmi.solution import Certificate

PACKAGE = Path(ilc.__file__).parent


def test_the_tree():
    assert issubclass(ilc.CertificateError, ilc.DesignError)
    assert not issubclass(ilc.CertificateError, ilc.InfeasibleDesignError)
    assert issubclass(ilc.StrictlyInfeasibleError, ilc.InfeasibleDesignError)
    assert issubclass(ilc.NumericalFailureError, ilc.DesignError)
    assert not issubclass(ilc.NumericalFailureError, ilc.InfeasibleDesignError)
    assert issubclass(ilc.DesignError, RuntimeError) and issubclass(ilc.TooLargeError, MemoryError)
    assert issubclass(ilc.StoreTamperedError, ilc.StoreError) and issubclass(ilc.StoreError, ValueError)
    assert NOT_CERTIFIED == (ilc.InfeasibleDesignError, ilc.CertificateError)
    # the tree the module's docstring draws names every class it exports
    doc = ilc.exceptions.__doc__
    for name in ilc.exceptions.__all__:
        if isinstance(getattr(ilc.exceptions, name), type) and name != "Status":
            assert name in doc, name


def test_the_status_vocabulary():
    S = ilc.Status
    groups = (S.NO_SOLUTION, S.NOTHING_KNOWN, S.CONTRADICTED)
    assert sum(len(g) for g in groups) == len(S.ALL)            # disjoint
    assert {v for k, v in vars(S).items() if k.isupper() and isinstance(v, str)} == S.ALL
    assert S.of_solver("empty") == S.INFEASIBLE and S.of_solver("unbounded") == S.UNBOUNDED
    assert S.of_solver("feasible") == S.UNKNOWN and S.of_solver("failure") == S.NUMERICAL_FAILURE
    assert ilc.InfeasibleDesignError("x").status == S.INFEASIBLE
    assert ilc.NumericalFailureError("x").status == S.NUMERICAL_FAILURE
    assert ilc.CertificateError("x").status == S.CERTIFICATE_FAILED
    assert ilc.InfeasibleDesignError("x", status="dual infeasible").status == S.UNKNOWN


def _status_arguments():
    """Every ``status=`` given to an exception in the package: a string or a ``Status.NAME``."""
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id.endswith("Error")):
                continue
            for kw in node.keywords:
                if kw.arg == "status":
                    yield path.relative_to(PACKAGE), kw.value


def test_every_status_raised_is_in_the_vocabulary():
    found = list(_status_arguments())
    assert len(found) >= 15
    for where, value in found:
        if isinstance(value, ast.Constant):
            raise AssertionError(f"{where}: a status written as a string ({value.value!r}); use ilc.Status")
        if isinstance(value, ast.Attribute) and isinstance(value.value, ast.Name) and value.value.id == "Status":
            assert getattr(ilc.Status, value.attr) in ilc.Status.ALL, where


def _failing_recheck(monkeypatch):
    def certify(self, values, margin):
        return Certificate(max_eigenvalues={"forced": 1.0}, margin=float(margin), bounds_ok=True, holds=False)

    monkeypatch.setattr(LMIProgram, "certify", certify)


def _small_program():
    prog = LMIProgram("a 2 x 2 Lyapunov inequality")
    prog.symmetric("P", 2)
    A = np.array([[0.5, 0.1], [0.0, 0.3]])
    prog.lmi("A'PA - P", lambda v, o: o.mm(o.mm(o.c(A).T, v.P), o.c(A)) - v.P)
    prog.positive("P > 0", lambda v, o: v.P)
    prog.bound("P <= I", lambda v, o: v.P, 1.0)
    return prog


def test_a_failed_recheck_is_not_an_infeasibility(monkeypatch):
    assert _small_program().solve().certificate.holds       # the program itself is fine
    _failing_recheck(monkeypatch)
    with pytest.raises(ilc.CertificateError, match="re-check fails") as info:
        try:
            _small_program().solve()
        except ilc.InfeasibleDesignError:                   # what a caller catching "no solution" writes
            pytest.fail("a failed re-check was caught as an infeasibility")
    assert info.value.status == ilc.Status.CERTIFICATE_FAILED


def test_a_search_still_says_no_to_a_failed_recheck(monkeypatch):
    A = np.array([[0.5, 0.2], [0.0, 0.4]])
    assert ilc.lyapunov_test([A], 1)[0] is True
    _failing_recheck(monkeypatch)
    assert ilc.lyapunov_test([A], 1) == (False, 0.0)        # not certified there, and no crash
