"""The LMI layer: block assembly, certificates, solver hygiene, against closed forms."""

import sys

import control as ct
import cvxopt
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control import lmi
from ilc_control.lmi import LMIProgram, NumericOps, PicosOps


def test_sym_fills_the_lower_triangle_and_checks_shapes():
    o = NumericOps()
    A, B = np.eye(2), np.array([[1.0], [2.0]])
    M = o.sym([[-2 * A, B], [-o.eye(1)]])
    np.testing.assert_array_equal(M, [[-2, 0, 1], [0, -2, 2], [1, 2, -1]])
    with pytest.raises(ilc.DimensionError, match=r"block \(0, 1\) is \(1, 2\), expected \(2, 1\)"):
        o.sym([[-A, B.T], [-o.eye(1)]])
    with pytest.raises(ilc.DimensionError, match="block row 1 has 2 blocks"):
        o.sym([[-A, B], [-o.eye(1), B]])


def test_picos_and_numpy_builders_agree():
    import picos
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    X = rng.normal(size=(3, 3))
    X = X + X.T

    def build(o, Xv):
        return o.sym([[-Xv + o.mm(o.c(A), Xv, o.c(A).T), o.mm(o.c(A), o.c(B))],
                      [-o.mm(o.c(B).T, o.c(B)) - 0.5 * o.eye(2)]])

    num = build(NumericOps(), X)
    pic = build(PicosOps(picos), picos.Constant(X)).value
    np.testing.assert_allclose(np.array(pic), num, atol=1e-12)


def _bounded_real_lemma(sys):
    """min gamma^2: [[A'PA - P + C'C, A'PB], [B'PA, B'PB - g I]] < 0 (discrete bounded real lemma)."""
    A, B, C = sys.A, sys.B, sys.C
    n, m = B.shape
    prog = LMIProgram("bounded real lemma")
    prog.symmetric("P", n)
    prog.scalar("g")
    prog.positive("P > 0", lambda v, o: v.P)
    prog.bound("P <= 1e4 I", lambda v, o: v.P, 1e4)
    # Schur form of the above with the C'C term moved out
    prog.lmi("BRL", lambda v, o: o.sym([
        [-v.P, o.mm(v.P, o.c(A)), o.mm(v.P, o.c(B)), None],
        [-v.P, None, o.c(C).T],
        [-v.g * o.eye(m), None],
        [-o.eye(C.shape[0])]]))
    return prog


def test_bounded_real_lemma_gives_the_hinf_norm_of_python_control():
    sys = ct.ss([[0.5, 1.0], [0.0, 0.8]], [[1.0], [1.0]], [[1.0, 0.0]], [[0.0]], 1)
    sol = _bounded_real_lemma(sys).solve(minimise=lambda v, o: v.g)
    gamma = np.sqrt(sol.objective)
    hinf = ct.norm(sys, "inf", tol=1e-10)
    assert hinf == pytest.approx(12.0, rel=1e-6)                 # closed form: |G(1)| = 12
    assert hinf <= gamma <= hinf * (1 + 1e-3)                    # within the back-off
    assert sol.certificate.holds and sol.certificate.worst < 0
    # independent: the returned P satisfies the Riccati-type inequality
    P, A, B, C = sol.P, sys.A, sys.B, sys.C
    M = np.block([[A.T @ P @ A - P + C.T @ C, A.T @ P @ B], [B.T @ P @ A, B.T @ P @ B - sol.objective]])
    assert np.linalg.eigvalsh(M).max() < 0


def test_infeasible_is_an_error_with_the_status():
    A = np.array([[1.1, 0.0], [0.0, 0.5]])   # not Schur stable: no Lyapunov P
    prog = LMIProgram("Lyapunov")
    prog.symmetric("P", 2)
    prog.positive("P > 0", lambda v, o: v.P)
    prog.bound("P <= I", lambda v, o: v.P, 1.0)
    prog.lmi("(30)", lambda v, o: o.sym([[-v.P, o.mm(o.c(A).T, v.P)], [-v.P]]))
    with pytest.raises(ilc.InfeasibleDesignError) as exc:
        prog.solve()
    assert exc.value.status.startswith("infeasible")


@pytest.fixture
def user_cvxopt_options():
    # cvxopt reads this very dict object, so change it in place (and put it back).
    opts = cvxopt.solvers.options
    saved = dict(opts)
    opts.clear()
    opts.update({"maxiters": 77, "refinement": 2, "show_progress": False})
    yield dict(opts)
    opts.clear()
    opts.update(saved)


def test_cvxopt_options_are_restored(user_cvxopt_options):
    proc = ilc.cases.injection_molding()
    ilc.design_inner_loop(proc, robust=False, model="delay_free")
    assert cvxopt.solvers.options == user_cvxopt_options
    test_infeasible_is_an_error_with_the_status()          # the error path restores them too
    assert cvxopt.solvers.options == user_cvxopt_options


@pytest.mark.filterwarnings("ignore::ilc_control.exceptions.InaccurateSolutionWarning")
def test_iterations_are_capped(monkeypatch):
    # With a cap of 2 interior-point iterations no design can be reached; the result must be
    # an error (or a warned, still certified, solution) - never a silent success.
    monkeypatch.setattr(lmi.program, "MAX_ITERATIONS", 2)
    proc = ilc.cases.injection_molding()
    with pytest.raises(ilc.InfeasibleDesignError):
        ilc.design_inner_loop(proc, model="delay_free")


def test_missing_solver_is_an_import_error(monkeypatch):
    proc = ilc.cases.injection_molding()
    with pytest.raises(ilc.SolverNotAvailableError, match="not installed"):
        ilc.design_inner_loop(proc, solver="no-such-solver")
    monkeypatch.setitem(sys.modules, "picos", None)
    with pytest.raises(ImportError, match="PICOS is needed"):
        ilc.design_inner_loop(proc)


def _random_process(n):
    # a stable SISO plant of n states (poles in (-0.9, 0.9), C B = 1) with a rank-one uncertainty
    rng = np.random.default_rng(0)
    den = np.poly(rng.uniform(-0.9, 0.9, n))
    num = np.concatenate([[0.0], rng.normal(size=n)])
    num[1] = 1.0
    unc = ilc.NormBoundedUncertainty(D=0.1 * rng.normal(size=(n, 1)), Fa=0.1 * rng.normal(size=(1, n)),
                                     Fb=[[0.1]], radius=0.2)
    return ilc.BatchProcess(plant=ilc.plant_from_tf(num, den), Bd=rng.normal(size=(n, 1)), tau=0, alpha=60,
                            reference=np.ones(61), uncertainty=unc)


def test_a_capped_minimisation_finds_the_full_minimisations_level(monkeypatch):
    # A 6-state robust Theorem 1 whose optimum is only approached (its minimisation ends 'unknown'):
    # 60 iterations give the level of 200 (the cap applies above MINIMISE_CAP_ABOVE unknowns only)
    import warnings

    import ilc_control.lmi.program as program

    p = _random_process(6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
        capped = ilc.design_inner_loop(p, model="delay_free")
        monkeypatch.setattr(program, "MINIMISE_ITERATIONS", program.MAX_ITERATIONS)
        full = ilc.design_inner_loop(p, model="delay_free")
    assert capped.solution.stages[0][1] == "unknown" and capped.valid and full.valid
    assert capped.gamma == pytest.approx(full.gamma, rel=1e-9)


def test_an_infeasible_minimisation_is_said_to_be_infeasible():
    # (70) for the same plant has no strict solution at all: CVXOPT's minimisation ends 'unknown' and
    # the back-off solve 'unbounded'; the margin problem is asked, and its verdict is the error
    import warnings

    from ilc_control.design.direct import direct_ilc_lmi

    p = _random_process(4)
    prog, _, _ = direct_ilc_lmi(p, disturbance="nonrepetitive", radius=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
        with pytest.raises(ilc.InfeasibleDesignError, match="strict LMI has no solution found") as exc:
            prog.solve(minimise=lambda v, o: v.rho)
        assert exc.value.status == "infeasible (no strict margin)" == ilc.Status.NO_STRICT_MARGIN
        assert isinstance(exc.value, ilc.StrictlyInfeasibleError)   # the diagnosis: the LMI alone has none
        # the margin problem alone, to its end, agrees: a negative largest margin
        with pytest.raises(ilc.InfeasibleDesignError, match="largest strict margin is -"):
            prog.solve()


def test_a_minimisation_capped_too_soon_is_run_to_the_full_cap(monkeypatch):
    # 5 iterations leave the minimisation's value below the optimum (its iterate is not feasible), so
    # the back-off fails there; the full minimisation then decides: the design is the uncapped one
    import warnings

    import ilc_control.lmi.program as program

    p = _random_process(4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
        full = ilc.design_inner_loop(p, model="delay_free")
        monkeypatch.setattr(program, "MINIMISE_ITERATIONS", 5)
        retried = ilc.design_inner_loop(p, model="delay_free")
    labels = [s[0] for s in retried.solution.stages]
    assert retried.valid and retried.gamma == pytest.approx(full.gamma, rel=1e-9)
    assert labels == ["minimise", "maximise margin"]        # the stages of the run that decided
