"""An LMI's size before it is solved, the full-information bound checked before a design, and the progress
of long computations (issue: minutes without a word).

The sizes are counted here by hand from the program's definition (a symmetric ``N x N`` Lyapunov matrix,
an ``m x N`` gain, one multiplier; the LMI block ``[Q, (AQ + BY)', (F Q)'; ., -Q + eps D D', 0; ., ., -eps I]``).
"""

from __future__ import annotations

import warnings

import pytest

import ilc_control as ilc
from ilc_control import _progress
from ilc_control.analysis.causal_lmis import stabilisability_radius_lmi
from ilc_control.analysis.radii import full_information
from ilc_control.lmi import lmi_size, size as size_module


def _expected(tau: int, n: int = 2, m: int = 1, q: int = 2) -> tuple[int, tuple[int, ...]]:
    N = n + tau * m
    return N * (N + 1) // 2 + m * N + 1, (2 * N + q, N, 1, N)


@pytest.mark.parametrize("tau", [0, 4, 10, 40])
def test_the_size_is_counted_from_the_program(tau):
    proc = ilc.cases.injection_molding(tau=tau)
    s = lmi_size(stabilisability_radius_lmi(*full_information(proc)))
    unknowns, blocks = _expected(tau)
    assert (s.unknowns, s.blocks) == (unknowns, blocks)
    entries = sum(b * (b + 1) // 2 for b in blocks)
    assert s.entries == entries
    assert s.memory == 3 * 8 * entries * unknowns
    assert s.seconds == pytest.approx(unknowns ** 2 * entries / size_module.RATE)


def test_a_program_too_large_is_refused_before_it_is_built(monkeypatch):
    def never(*args, **kwargs):
        raise AssertionError("the PICOS problem was built")

    monkeypatch.setattr("ilc_control.lmi.program.picos_problem", never)
    proc = ilc.cases.injection_molding(tau=200)
    unknowns, _ = _expected(200)
    assert unknowns == 20706
    with pytest.raises(ilc.TooLargeError, match=r"20706 unknowns.*GiB, above the limit") as info:
        ilc.stabilisability_radius(proc, tol=1e-2)
    assert isinstance(info.value, MemoryError)
    # the design refuses the same way: Theorem 1 on the delay-free model (small) solves, the certificate
    # of the loop that runs (the delayed state) is refused
    monkeypatch.undo()
    with pytest.raises(ilc.TooLargeError, match="set_memory_limit"):
        ilc.design_inner_loop(proc, radius=0.0)


def test_a_slow_solve_warns_with_its_size(monkeypatch):
    monkeypatch.setattr(size_module, "SLOW_SECONDS", 0.0)
    proc = ilc.cases.injection_molding(tau=4)
    unknowns, _ = _expected(4)
    with pytest.warns(ilc.SlowSolveWarning, match=f"{unknowns} unknowns"):
        stabilisability_radius_lmi(*full_information(proc)).optimum(lambda v, o: v.w, sense="min")


def test_the_paper_sized_programs_do_not_warn():
    proc = ilc.cases.injection_molding(tau=10)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ilc.SlowSolveWarning)
        estimate = lmi_size(stabilisability_radius_lmi(*full_information(proc))).seconds    # a formula, not a clock
        assert estimate < size_module.SLOW_SECONDS
        ilc.stabilisability_radius(proc, tol=1e-2)


def test_a_radius_beyond_the_full_information_bound_is_refused_after_the_bound_alone(monkeypatch):
    proc = ilc.cases.injection_molding(tau=10)
    bound = ilc.stabilisability_radius(proc, tol=1e-2)
    assert bound < proc.uncertainty.radius          # the default radius (0.5) is beyond it
    solved = []
    real = _progress.starting
    monkeypatch.setattr("ilc_control.lmi.run.starting", lambda what: (solved.append(what), real(what)))
    with pytest.raises(ilc.InfeasibleDesignError, match=f"stabilisability_radius = {bound:.4g}") as info:
        ilc.design_inner_loop(proc)
    assert info.value.status == "beyond the full-information bound"
    assert solved == []                             # the bound was cached: not one solve more


@pytest.fixture
def shown():
    old = ilc.set_progress(True)        # capsys's stderr is not a terminal, where the default draws nothing
    yield
    ilc.set_progress(old)


def test_progress_is_drawn_on_a_terminal_only_by_default(monkeypatch, capsys):
    monkeypatch.setattr(_progress, "DELAY", 0.0)
    assert ilc.set_progress(None) is None
    ilc.certify(ilc.cases.injection_molding(tau=4), ilc.cases.paper_gains(1, "indirect"))
    assert capsys.readouterr().err == ""


def test_progress_shows_one_line_for_a_long_call(monkeypatch, capsys, shown):
    monkeypatch.setattr(_progress, "DELAY", 0.0)
    proc = ilc.cases.injection_molding(tau=4)
    law = ilc.cases.paper_gains(1, "indirect")
    ilc.certify(proc, law)
    err = capsys.readouterr().err
    assert "certify: " in err and " solves [" in err
    # the radii certify inside: the outer call's bar counts their solves, no second bar
    ilc.certified_radius(proc, law, part="inner", tol=1e-2)
    err = capsys.readouterr().err
    assert "certified_radius: " in err and "certify: " not in err


def test_progress_can_be_turned_off_and_muted(monkeypatch, capsys, shown):
    monkeypatch.setattr(_progress, "DELAY", 0.0)
    proc = ilc.cases.injection_molding(tau=4)
    law = ilc.cases.paper_gains(1, "indirect")
    old = ilc.set_progress(False)
    try:
        assert old is True
        ilc.certify(proc, law)
    finally:
        ilc.set_progress(old)
    with _progress.quiet():
        ilc.certify(proc, law)
    assert capsys.readouterr().err == ""
    with pytest.raises(TypeError, match="expected True, False or None, got 'no'"):
        ilc.set_progress("no")
