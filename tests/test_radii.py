"""Radii in one SDP, against the bisection they replace, and the solver's breakdowns told apart from
infeasibility.

The bisection (``bisect_radius`` of the certificate's own strict LMI, re-checked in numpy) is the
independent reference: the one-solve radius must be certified where it is returned, and lie within
the tolerance below the bisection's bracket. The values in comments were measured with both.
"""

import warnings

import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.analysis import radii
from ilc_control.analysis.causal_lmis import robust_stability_lmi, trial_lmi
from ilc_control.laws.causal import learning_loop
from ilc_control.laws.repetitive import trial_process
from ilc_control.design.inner_radius import largest_radius
from ilc_control.lmi import LMIProgram
from ilc_control.lmi import run as lmi_run


@pytest.fixture(scope="module")
def procs():
    return {tau: ilc.cases.injection_molding(tau=tau) for tau in (4, 10)}


def _solved(prog):
    try:
        return prog.solve(fallback=False)
    except ilc.DesignError:         # nothing is certified by an infeasible LMI or a solver failure
        return None


def _bisection(proc, law, part, tol):
    loop = law.uncertain_loop(proc, "causal", "natural")
    trial = trial_process(learning_loop(law, proc, "causal"), *law.learning_gains) if part == "all" else None

    def holds(r):
        if _solved(robust_stability_lmi(loop, r)) is None:
            return False
        return trial is None or _solved(trial_lmi(*trial, r)) is not None

    return radii.bisect_radius(holds, tol)


# the full law at tau = 10 (0.10159 against the bisection's 0.10155) is measured by
# benchmarks/bench_radii.py: its bisection reference costs 10 s of the suite's budget
@pytest.mark.parametrize("tau, part", [(4, "inner"), (10, "inner"), (4, "all")])
def test_one_solve_radius_is_the_bisections(procs, tau, part):
    # measured: inner 0.47928 / 0.22302 (bisection 0.47925 / 0.22290), the full law 0.20012 / 0.10159
    proc, tol = procs[tau], 1e-3
    law = ilc.cases.paper_gains(2, "indirect")
    r = ilc.certified_radius(proc, law, part=part, tol=tol)
    lo = _bisection(proc, law.inner if part == "inner" else law, part, tol)
    hi = lo / (1 - tol)                          # the bisection's bracket [lo, hi] holds the optimum
    assert lo * (1 - tol) <= r <= hi
    assert ilc.certify(proc, law, radius=r, part=part, search=False).certified


def test_stabilisability_radius_is_the_bisections_and_is_cached(procs):
    proc, tol = procs[10], 1e-3
    r = ilc.stabilisability_radius(proc, tol=tol)
    lo = radii.bisect_radius(lambda x: radii._stabilisable(*radii.full_information(proc), x), tol)
    assert lo * (1 - tol) <= r <= lo / (1 - tol)           # measured 0.46924 (bisection) / 0.46941 (SDP)
    calls = []
    real = radii.radius_optimum
    try:
        radii.radius_optimum = lambda *a, **k: calls.append(1) or real(*a, **k)
        assert ilc.stabilisability_radius(ilc.cases.injection_molding(tau=10), tol=tol) == r
        assert not calls                                   # the same process's matrices: no solve
        ilc.stabilisability_radius(proc, tol=2e-3)
        assert calls                                       # another tolerance: solved
    finally:
        radii.radius_optimum = real


def test_theorem1_largest_radius_is_the_bisections(procs):
    aug = procs[4].augmented()
    tol = 1e-2
    r = largest_radius(aug, 1e4, "cvxopt", tol=tol)

    def solves(x):
        prog, _, _ = ilc.design.inner.inner_loop_lmi(aug, radius=x)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
                prog.solve()
            return True
        except ilc.DesignError:
            return False

    lo = radii.bisect_radius(solves, tol)
    assert lo * (1 - tol) <= r <= lo / (1 - tol)          # measured 1.2729 (SDP)
    assert solves(r)


def test_destabilising_radius_is_an_upper_bound_with_a_delta(procs):
    proc, law = procs[4], ilc.cases.paper_gains(2, "indirect")
    bad = ilc.destabilising_radius(proc, law, part="inner", tol=1e-3)
    cert = ilc.certified_radius(proc, law, part="inner", tol=1e-3)
    assert cert <= bad
    # at the radius returned the search (the same seed) finds a Delta that destabilises the loop,
    # which python-control's poles confirm
    found = ilc.certify(proc, law, radius=bad * (1 + 1e-9), part="inner")
    assert found.destabilising is not None and np.linalg.norm(found.destabilising, 2) <= bad * (1 + 1e-9)
    loop = law.uncertain_loop(proc, "causal", "natural")
    assert max(abs(loop.statespace(found.destabilising).poles())) >= 1 - 1e-9


def test_a_process_without_uncertainty_has_no_radius():
    proc = ilc.cases.injection_molding(tau=4)
    plain = ilc.BatchProcess(plant=proc.plant, Bd=proc.Bd, tau=4, alpha=proc.alpha, reference=proc.reference)
    with pytest.raises(ValueError, match="no uncertainty"):
        ilc.certified_radius(plain, ilc.cases.paper_gains(1, "indirect"))
    with pytest.raises(ValueError, match="no uncertainty"):
        ilc.stabilisability_radius(plain)
    with pytest.raises(TypeError, match="BatchProcess"):
        ilc.stabilisability_radius(None)


@pytest.mark.parametrize("tol", [1e-300, 1e-13, 0.0, 1.0, float("nan")])
def test_tolerances_below_float_spacing_are_refused(procs, tol):
    law = ilc.cases.paper_gains(2, "indirect")
    with pytest.raises(ValueError, match="tol"):
        ilc.certified_radius(procs[4], law, tol=tol)
    with pytest.raises(ValueError, match="tol"):
        ilc.destabilising_radius(procs[4], law, tol=tol)


def test_every_bisection_has_a_cap():
    # a predicate that always holds would double for ever; one that flips at random never settles
    assert radii.bisect_radius(lambda r: True, 1e-3) <= radii.RADIUS_CAP
    rng = np.random.default_rng(0)
    calls = []
    radii.bisect_radius(lambda r: calls.append(r) or bool(rng.integers(2)) or r == 0, 1e-12, hi=1.0)
    assert len(calls) <= 2 + radii.MAX_DOUBLINGS + radii.MAX_HALVINGS


def test_theorem3_at_radius_0_designs():
    # the S-procedure rows are dropped at radius 0: a nominal LMI (it ended 'unknown' with them)
    proc = ilc.cases.injection_molding(tau=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
        inner = ilc.design_inner_loop(proc, model="delay_free")
        for dist in ("repetitive", "nonrepetitive"):
            d = ilc.design_indirect_ilc(proc, inner, disturbance=dist, radius=0, model="delay_free")
            assert d.status == "optimal" and d.radius == 0
            assert ilc.certify(proc, d, radius=0, model="delay_free", search=False).certified
            assert ilc.stability_along_trial(proc, d.law, radius=0).stable


def _lyapunov(A):
    prog = LMIProgram("Lyapunov")
    prog.symmetric("P", A.shape[0])
    prog.positive("P > 0", lambda v, o: v.P)
    prog.lmi("A'PA - P < 0", lambda v, o: o.mm(o.c(A).T, v.P, o.c(A)) - v.P)
    prog.bound("P <= I", lambda v, o: v.P, 1.0)
    return prog


def test_a_breakdown_is_retried_with_the_other_kkt_solvers(monkeypatch):
    # CVXOPT's "float division by zero" in its scaling update, as on a BLAS kernel where (70) at
    # radius 1 broke down with LDL and QR: the next KKT solver is tried and the design is made
    import picos

    real = picos.Problem.solve
    tried = []

    def flaky(self, **kw):
        tried.append(kw.get("cvxopt_kktsolver"))
        if kw.get("cvxopt_kktsolver") == "ldl":
            raise ZeroDivisionError("float division by zero")
        return real(self, **kw)

    monkeypatch.setattr(picos.Problem, "solve", flaky)
    sol = _lyapunov(np.array([[0.5, 1.0], [0.0, 0.8]])).solve()
    assert sol.certificate.holds and tried[:2] == ["ldl", "ldl2"]


def test_a_breakdown_on_every_kkt_solver_is_a_numerical_failure_not_infeasible(monkeypatch):
    import picos

    def broken(self, **kw):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(picos.Problem, "solve", broken)
    with pytest.raises(ilc.NumericalFailureError, match="numerical failure, not a proof of infeasibility") as err:
        _lyapunov(np.array([[0.5, 1.0], [0.0, 0.8]])).solve()
    assert not isinstance(err.value, ilc.InfeasibleDesignError)
    assert isinstance(err.value, ilc.DesignError) and err.value.status == "numerical failure"
    assert all(k in str(err.value) for k in lmi_run.KKT_ORDER_SMALL)


def _every_kkt_solver_breaks_down_first(monkeypatch):
    """CVXOPT's breakdown on every KKT solver of the first problem posed, then solves as usual; the
    KKT solver of every call is recorded in the list returned."""
    import picos

    real = picos.Problem.solve
    calls = []

    def flaky(self, **kw):
        calls.append(kw.get("cvxopt_kktsolver"))
        if len(calls) <= len(lmi_run.KKT_ORDER_SMALL):
            raise ZeroDivisionError("float division by zero")
        return real(self, **kw)

    monkeypatch.setattr(picos.Problem, "solve", flaky)
    return calls


def test_a_breakdown_of_every_kkt_solver_is_retried_on_the_balanced_problem(monkeypatch):
    # every KKT solver breaks down on the problem as posed; the balanced one (each strict constraint
    # scaled to unit data, the same feasible set) gets through, to the same optimum
    A = np.array([[0.5, 1.0], [0.0, 0.8]])
    undisturbed = _lyapunov(A).solve()
    calls = _every_kkt_solver_breaks_down_first(monkeypatch)
    sol = _lyapunov(A).solve()
    assert sol.certificate.holds and calls == list(lmi_run.KKT_ORDER_SMALL) + ["ldl"]
    assert [s[0] for s in sol.stages] == ["maximise margin (balanced)"]
    assert sol.certificate.margin == pytest.approx(undisturbed.certificate.margin, rel=1e-6)
    np.testing.assert_allclose(sol.values["P"], undisturbed.values["P"], rtol=1e-5, atol=1e-7)


def test_a_minimisation_that_breaks_down_is_retried_balanced_to_the_same_optimum(monkeypatch):
    from ilc_control.lmi import LMIProgram

    def program():
        A = np.array([[0.5, 1.0], [0.0, 0.8]])
        prog = LMIProgram("smallest P bound")
        prog.symmetric("P", 2)
        prog.scalar("w")
        prog.positive("P > 0", lambda v, o: v.P)
        prog.lmi("A'PA - P + I < 0", lambda v, o: o.mm(o.c(A).T, v.P, o.c(A)) - v.P + o.eye(2))
        prog.lmi("P < w I", lambda v, o: v.P - v.w * o.eye(2))
        return prog

    objective = lambda v, o: 1000.0 * v.w          # noqa: E731 (normalised by 1/1000 when balanced)
    undisturbed = program().solve(minimise=objective)
    calls = _every_kkt_solver_breaks_down_first(monkeypatch)
    sol = program().solve(minimise=objective)
    assert [s[0] for s in sol.stages] == ["minimise (balanced)", "maximise margin"]
    assert sol.certificate.holds and calls == list(lmi_run.KKT_ORDER_SMALL) + ["ldl", "ldl"]
    # w* is the largest eigenvalue of the Lyapunov solution of A'PA - P + I = 0 (a closed form)
    import scipy.linalg
    w_star = np.linalg.eigvalsh(scipy.linalg.solve_discrete_lyapunov(np.array([[0.5, 1.0], [0.0, 0.8]]).T, np.eye(2)))[-1]
    assert sol.objective == pytest.approx(undisturbed.objective, rel=1e-6)
    assert w_star * 1000 <= sol.objective <= w_star * 1000 * (1 + 2e-3)


def test_balancing_scales_each_constraint_to_unit_data():
    from ilc_control.lmi.assemble import constraint_scales

    prog = _lyapunov(np.array([[0.5, 1.0], [0.0, 0.8]]))
    prog.lmi("small", lambda v, o: 1e-4 * v.P - 1e-3 * o.eye(2))
    lmis, positives = constraint_scales(prog)
    # A'PA - P at P = I: [[-0.75, 0.5], [0.5, 0.64]], its largest entry 0.75; the small one's 1e-3
    assert lmis == pytest.approx([1 / 0.75, 1e3]) and positives == pytest.approx([1.0])


def test_an_infeasible_lmi_is_still_infeasible():
    with pytest.raises(ilc.InfeasibleDesignError):
        _lyapunov(np.array([[1.5, 0.0], [0.0, 0.8]])).solve()       # not stable: no P


def test_direct_70_at_radius_1_designs():
    # failed with a ZeroDivisionError inside CVXOPT on AMD Zen / OPENBLAS_CORETYPE=Haswell kernels;
    # gamma_d 9.18766 under OPENBLAS_CORETYPE=Nehalem, where LDL gets through
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
        d = ilc.design_direct_ilc(ilc.cases.injection_molding(tau=4), disturbance="nonrepetitive", radius=1.0,
                                  model="delay_free")
    assert d.gamma == pytest.approx(9.18766, rel=1e-5) and d.certificate.holds
