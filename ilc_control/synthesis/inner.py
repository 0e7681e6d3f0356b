"""Theorem 1: the robust H-infinity inner loop (observer gain L, feedback K1, K2).

The LMI solved by default is (14) corrected as ERRATA A1 says: block (2, 4) is
``W C~^T``. As printed (``C~^T``) the problem is invariant under
``(W, P, R, eps, rho) -> (tW, tP, tR, t eps, rho / t)``, so its infimum is 0 and never
attained; ``formulation="as_printed"`` builds it anyway, for teaching, and its
rho_c then falls with the bound put on W.

Gains are recovered exactly through the structure of ERRATA A2:
``W = diag(W11, W22)``, ``C W22 = N C``, ``P = [P1, -M C]``, ``R = [[0, Z C], [0, -Z C]]``,
so ``L = Z N^-1``, ``K1 = M N^-1``, ``K2 = P1 W11^-1 + K1 C``.
"""

import warnings
from dataclasses import dataclass, field

import control as ct
import numpy as np

from .._validation import as_positive_float, choice
from ..lmi import Certificate, LMIProgram, LMISolution, NumericOps
from .common import W_BOUND, Composite, check_process, hinf_norm, radius_of, require_checks
from .structure import OutputStructure

__all__ = ["design_inner_loop", "InnerLoopDesign", "inner_loop_lmi", "disturbance_loop"]

FORMULATIONS = ("corrected", "as_printed")


@dataclass(frozen=True, eq=False)
class InnerLoopDesign:
    """A certified Theorem 1 design.

    Attributes
    ----------
    L, K1, K2 : ndarray
        Observer gain and inner-loop law (9).
    gamma, rho : float
        Certified H-infinity level ``gamma_c`` and ``rho_c = gamma_c^2``.
    certificate : Certificate
        The LMI re-evaluated in numpy at the solution.
    closed_loop : control.StateSpace
        The nominal loop (12), ``d -> e_r``.
    hinf_norm : float
        Its true H-infinity norm by ``ct.norm``; never above ``gamma``.
    spectral_radius : float
        Largest spectral radius of ``A_hat`` over the uncertainty set (vertices and a
        grid of frozen ``Delta = kappa I``).
    frozen_hinf_max : float
        Largest H-infinity norm of the frozen-``kappa`` loops over that grid (the LMI
        bounds it by ``gamma`` too, for time-varying Delta as well).
    recovery_error : float
        ``max |P W^-1 - [K2 - K1 C, -K1 C]|`` and the same for ``R``: zero to round-off.
    """

    L: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    gamma: float
    rho: float
    radius: float
    robust: bool
    formulation: str
    certificate: Certificate
    solution: LMISolution
    closed_loop: ct.StateSpace
    hinf_norm: float
    spectral_radius: float
    frozen_hinf_max: float
    recovery_error: float
    w_bound: float
    C: np.ndarray
    checks: dict = field(default_factory=dict)

    @property
    def Ktilde(self):
        """``K~ = [K2 - K1 C, -K1 C]`` of (13)."""
        return np.hstack([self.K2 - self.K1 @ self.C, -self.K1 @ self.C])

    @property
    def valid(self):
        return self.certificate.holds and all(self.checks.values())

    def __repr__(self):
        return (f"InnerLoopDesign(gamma={self.gamma:.6g}, radius={self.radius}, "
                f"formulation={self.formulation!r}, {self.certificate})")


def disturbance_loop(process, L, K1, K2, kappa=0.0):
    """The inner loop (12) ``d -> e_r`` for any gains, at a frozen ``Delta = kappa I``.

    Examples
    --------
    >>> import control as ct, ilc_control as ilc
    >>> from ilc_control.synthesis import disturbance_loop
    >>> g = ilc.cases.paper_gains(2, "indirect")
    >>> sys = disturbance_loop(ilc.cases.injection_molding(), g.L, g.K1, g.K2)
    >>> round(float(ct.norm(sys, "inf")), 3)   # the paper's "gamma_c = 5.2622e-5" loop
    3.591
    """
    C = process.C
    L, K1, K2 = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (L, K1, K2))
    c = Composite.of(process, process.radius)
    Kt = np.hstack([K2 - K1 @ C, -K1 @ C])
    LC = L @ C
    Lt = np.block([[np.zeros_like(LC), LC], [np.zeros_like(LC), -LC]])
    return ct.ss(c.closed_loop_A(Kt, Lt, kappa), c.Bdh, -c.Ct, np.zeros((c.p, c.nd)), process.plant.dt,
                 inputs=[f"d[{i}]" for i in range(c.nd)], outputs=[f"e_r[{i}]" for i in range(c.p)],
                 name="inner loop (12), d -> e_r")


def inner_loop_lmi(process, *, radius, formulation="corrected", w_bound=W_BOUND):
    """The LMI program of Theorem 1 (robust if ``radius > 0``), with its structure."""
    c = Composite.of(process, radius)
    st = OutputStructure(process.C)
    n, m, p, nd, q = c.n, c.m, c.p, c.nd, c.q
    C = process.C
    robust = radius > 0
    prog = LMIProgram(f"Theorem 1 ({formulation}{', robust' if robust else ', nominal'})")
    prog.symmetric("W11", n)
    st.declare(prog, "W22_")
    prog.matrix("P1", m, n)
    prog.matrix("M", m, p)
    prog.matrix("Z", n, p)
    prog.scalar("rho")
    if robust:
        prog.scalar("eps")

    def W(v, o):
        return st.W(v, o, "W22_")

    def P(v, o):
        return o.block([[v.P1, -o.mm(v.M, o.c(C))]])

    def R(v, o):
        return st.observer_term(v.Z, o)

    def big(v, o):
        Wv = W(v, o)
        AW = o.mm(o.c(c.A1), Wv) + o.mm(o.c(c.B1), P(v, o)) + R(v, o)
        WCt = o.c(c.Ct.T) if formulation == "as_printed" else o.mm(Wv, o.c(c.Ct.T))
        if not robust:
            return o.sym([[-Wv, AW, o.c(c.Bdh), None],
                          [-Wv, None, WCt],
                          [-v.rho * o.eye(nd), None],
                          [-o.eye(p)]], name="(14)")
        FW = o.mm(o.c(c.F1), Wv) + o.mm(o.c(c.Fb), P(v, o))
        return o.sym([[-Wv, AW, o.c(c.Bdh), None, None, v.eps * o.c(c.D0)],
                      [-Wv, None, WCt, FW.T, None],
                      [-v.rho * o.eye(nd), None, None, None],
                      [-o.eye(p), None, None],
                      [-v.eps * o.eye(q), None],
                      [-v.eps * o.eye(q)]], name="(14)")

    prog.lmi("(14)" if robust else "(14) with Delta = 0", big)
    prog.positive("W > 0", W)
    if robust:
        prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.bound(f"W <= {w_bound:g} I", W, w_bound)
    return prog, st, (W, P, R)


def design_inner_loop(process, *, robust=True, radius=None, formulation="corrected",
                      w_bound=W_BOUND, solver="cvxopt", kappa_grid=21):
    """Theorem 1: minimise rho_c = gamma_c^2 over the robust H-infinity LMI (14).

    Parameters
    ----------
    process : BatchProcess
    robust : bool
        False: the nominal form (Delta = 0), the loop the paper designs with (22)
        for Case 1; (22) is (14) without the uncertainty rows and columns.
    radius : float, optional
        Uncertainty radius; default the process's own (ERRATA A10).
    formulation : {"corrected", "as_printed"}
        ``"as_printed"`` reproduces the paper's (14) and its artifact (ERRATA A1).
    w_bound : float
        ``W <= w_bound I``, which makes boundary optima attainable (ERRATA A9).

    Returns
    -------
    InnerLoopDesign

    Raises
    ------
    InfeasibleDesignError, CertificateError, SolverNotAvailableError

    Examples
    --------
    >>> import ilc_control as ilc
    >>> inner = ilc.design_inner_loop(ilc.cases.injection_molding())
    >>> inner.gamma >= 1 and inner.hinf_norm <= inner.gamma and inner.certificate.holds
    True
    """
    check_process(process)
    choice("formulation", formulation, FORMULATIONS)
    w_bound = as_positive_float("w_bound", w_bound)
    r = radius_of(process, radius, robust)
    prog, st, (Wf, Pf, Rf) = inner_loop_lmi(process, radius=r, formulation=formulation, w_bound=w_bound)
    sol = prog.solve(minimise=lambda v, o: v.rho, solver=solver)
    val = sol.values
    C = process.C
    N = st.N(val, "W22_")
    Ninv = np.linalg.inv(N)
    L = val["Z"] @ Ninv
    K1 = val["M"] @ Ninv
    K2 = np.linalg.solve(val["W11"].T, val["P1"].T).T + K1 @ C
    # Exactness of recovery (15): P W^-1 and R W^-1 in the required shapes.
    o = NumericOps()
    v = prog.numeric(val)
    Wn = Wf(v, o)
    Winv = np.linalg.inv(Wn)
    Kt = np.hstack([K2 - K1 @ C, -K1 @ C])
    Lt = np.block([[np.zeros_like(L @ C), L @ C], [np.zeros_like(L @ C), -L @ C]])
    rec = max(np.max(np.abs(Pf(v, o) @ Winv - Kt)), np.max(np.abs(Rf(v, o) @ Winv - Lt)))
    rec_rel = rec / max(1.0, np.max(np.abs(Kt)), np.max(np.abs(Lt)))
    cl = disturbance_loop(process, L, K1, K2)
    rho = float(val["rho"].reshape(-1)[0])
    gamma = float(np.sqrt(rho))
    hn = hinf_norm(cl)
    kappas = np.unique(np.concatenate([[-r, 0.0, r], np.linspace(-r, r, kappa_grid)])) if r > 0 else [0.0]
    radii, frozen = [], []
    for k in kappas:
        sys_k = disturbance_loop(process, L, K1, K2, k)
        radii.append(np.max(np.abs(np.linalg.eigvals(sys_k.A))))
        frozen.append(hinf_norm(sys_k))
    checks = {
        "hinf_norm <= gamma": bool(hn <= gamma * (1 + 1e-6)),
        "stable over the uncertainty set": bool(max(radii) < 1),
        "recovery exact": bool(rec_rel < 1e-10),
    }
    if formulation == "corrected":
        checks["frozen-kappa H-infinity <= gamma"] = bool(max(frozen) <= gamma * (1 + 1e-6))
    if formulation == "corrected":
        require_checks(checks, "Theorem 1")
    if formulation == "as_printed" and not checks["hinf_norm <= gamma"]:
        warnings.warn(
            f"(14) as printed: its gamma_c = {gamma:.4g} is not an H-infinity bound (the true norm is"
            f" {hn:.4g}); rho_c only reflects the bound W <= {w_bound:g} I (ERRATA A1)", UserWarning,
            stacklevel=2)
    design = InnerLoopDesign(
        L=L, K1=K1, K2=K2, gamma=gamma, rho=rho, radius=r, robust=r > 0, formulation=formulation,
        certificate=sol.certificate, solution=sol, closed_loop=cl, hinf_norm=hn,
        spectral_radius=float(max(radii)), frozen_hinf_max=float(max(frozen)),
        recovery_error=float(rec_rel), w_bound=w_bound, C=C, checks=checks)
    return design
