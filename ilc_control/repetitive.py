"""The ILC loops as discrete linear repetitive processes, and stability along the trial.

For any gains (designed or published), the trial-to-trial dynamics are (28)
(indirect law) or (63) (direct law):

``eta_k+1(t+1) = A eta_k+1(t) + B e_k(t) + Bw dd_k+1(t)``,
``e_k+1(t) = C eta_k+1(t) + D e_k(t) + Dw dd_k+1(t)``,

with ``eta = [delta xi; e_k(t-1)]`` and ``Xi = [[A, B], [C, D]]`` (29). Stability along
the trial holds iff ``rho(A) < 1``, ``rho(D) < 1`` and ``rho(G(e^jw)) < 1`` for all w,
``G(z) = C (zI - A)^-1 B + D`` (the trial-to-trial error map). The 2D Lyapunov
test (30) needs a block-diagonal ``S = diag(S_state, S_pass)`` (ERRATA A5): with a
full S it only proves ``rho(Xi) < 1``.

Everything is evaluated nominally and over the uncertainty set: the vertices
``kappa = +-radius`` and a grid of frozen ``Delta = kappa I``.
"""

from dataclasses import dataclass, field

import numpy as np

from ._validation import as_int
from .composite import Composite
from .exceptions import DimensionError, InfeasibleDesignError
from .gains import DirectGains, IndirectGains

__all__ = ["RepetitiveProcess", "repetitive_form", "stability_along_trial", "analyse_xi", "lifted_map",
           "finite_trial_convergence",
           "lyapunov_test", "PointAnalysis", "StabilityReport"]


@dataclass(frozen=True)
class RepetitiveProcess:
    """State-space data of a discrete linear repetitive process (28)/(63)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Bw: np.ndarray
    Dw: np.ndarray
    kappa: float = 0.0

    @property
    def Xi(self):
        """The system matrix (29)/(65)."""
        return np.block([[self.A, self.B], [self.C, self.D]])

    @property
    def n_state(self):
        return self.A.shape[0]


def repetitive_form(process, gains, kappa=0.0):
    """The repetitive process (28) (IndirectGains) or (63) (DirectGains) at a frozen ``Delta = kappa I``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding()
    >>> rp = ilc.repetitive_form(proc, ilc.cases.paper_gains(1, "indirect"))
    >>> rp.Xi.shape
    (6, 6)
    """
    c = Composite.of(process, process.radius)
    C = process.C
    n, p = c.n, c.p
    Delta = float(kappa) * np.eye(c.q)
    dB1 = c.D0u @ Delta @ c.Fb          # [0; dB]
    Z = np.zeros
    if isinstance(gains, IndirectGains):
        gains.check(process)
        Kt = np.hstack([gains.K2 - gains.K1 @ C, -gains.K1 @ C])
        LC = gains.L @ C
        Lt = np.block([[Z((n, n)), LC], [Z((n, n)), -LC]])
        Ah = c.closed_loop_A(Kt, Lt, kappa)
        Bh = (c.B1 + dB1) @ gains.K1
        B1h, B0h = Bh @ gains.K, Bh @ gains.K4
    elif isinstance(gains, DirectGains):
        gains.check(process)
        Kt = np.hstack([gains.Kd1, Z((c.m, n))])
        LC = gains.Ld @ C
        Lt = np.block([[Z((n, n)), LC], [Z((n, n)), -LC]])
        Ah = c.closed_loop_A(Kt, Lt, kappa)
        B1h, B0h = (c.B1 + dB1) @ gains.Kd, (c.B1 + dB1) @ gains.Kd3
    else:
        raise TypeError(f"gains: expected IndirectGains or DirectGains, got {type(gains).__name__}")
    Ct = c.Ct
    A = np.block([[Ah, B1h], [Z((p, 2 * n)), Z((p, p))]])
    B = np.vstack([B0h, np.eye(p)])
    Cr = np.hstack([-Ct @ Ah, -Ct @ B1h])
    D = np.eye(p) - Ct @ B0h
    Bw = np.vstack([c.Bdh, Z((p, c.nd))])
    Dw = -Ct @ c.Bdh                     # ERRATA A4: -C~ B^_d
    return RepetitiveProcess(A=A, B=B, C=Cr, D=D, Bw=Bw, Dw=Dw, kappa=float(kappa))


@dataclass(frozen=True)
class PointAnalysis:
    """Stability along the trial of one frozen realisation.

    ``state_radius`` = rho(A); ``pass_radius`` = rho(D); ``max_rho_G`` = max_w rho(G(e^jw));
    ``max_gain_G`` = max_w ||G(e^jw)|| (below 1: the error contracts in l2 from trial to trial);
    ``hinf_2d`` = sup over both frequencies of the map from the disturbance change to the error.
    """

    kappa: float
    state_radius: float
    pass_radius: float
    max_rho_G: float
    max_gain_G: float
    gain_at_dc: float
    hinf_2d: float

    @property
    def stable(self):
        return bool(self.state_radius < 1 and self.pass_radius < 1 and self.max_rho_G < 1)


def _freq_responses(A, B, C, D, w):
    z = np.exp(1j * w)[:, None, None]
    M = z * np.eye(A.shape[0])[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B, (w.size,) + B.shape))
    return C[None] @ X + D[None]


def analyse_xi(A, B, C, D, Bw=None, Dw=None, *, frequencies=2048, kappa=0.0):
    """Stability-along-the-trial measures of ``Xi = [[A, B], [C, D]]``."""
    w = np.linspace(0.0, np.pi, as_int("frequencies", frequencies, minimum=8))
    rhoA = float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0
    rhoD = float(np.max(np.abs(np.linalg.eigvals(D))))
    if rhoA >= 1:
        return PointAnalysis(kappa, rhoA, rhoD, np.inf, np.inf, np.inf, np.inf)
    G = _freq_responses(A, B, C, D, w)
    rhoG = np.max(np.abs(np.linalg.eigvals(G)), axis=-1)
    gainG = np.linalg.norm(G, 2, axis=(-2, -1))
    h2d = np.inf
    if Bw is not None:
        H = _freq_responses(A, Bw, C, Dw, w)
        if gainG.max() >= 1 and G.shape[-1] == 1:
            h2d = np.inf
        elif G.shape[-1] == 1:
            # sup over the trial frequency theta of |H| / |1 - e^{j theta} G| is |H| / (1 - |G|)
            h2d = float(np.max(np.abs(H[:, 0, :]).max(axis=-1) / np.maximum(1 - np.abs(G[:, 0, 0]), 0)))
        else:
            theta = np.linspace(0, 2 * np.pi, 257)[:, None, None, None]
            Mt = np.eye(G.shape[-1]) - np.exp(1j * theta) * G[None]
            h2d = float(np.max(np.linalg.norm(np.linalg.solve(Mt, np.broadcast_to(H, Mt.shape[:2] + H.shape[1:])),
                                              2, axis=(-2, -1))))
    return PointAnalysis(kappa, rhoA, rhoD, float(rhoG.max()), float(gainG.max()),
                         float(gainG[0]), h2d)


def lyapunov_test(Xis, n_state, *, block_diagonal=True, solver="cvxopt"):
    """The 2D Lyapunov test (30): is there ``S > 0`` with ``Xi^T S Xi - S < 0`` for every Xi given?

    Parameters
    ----------
    Xis : array or sequence of arrays
        One system matrix, or several (e.g. the vertices of the uncertainty set): one
        common S must work for all.
    n_state : int
        Size of the state block; ``S = diag(S_state, S_pass)`` when ``block_diagonal``
        (ERRATA A5), a full S otherwise.

    Returns
    -------
    (bool, float)
        Feasible, and the certified margin (0 when infeasible).
    """
    from .lmi import LMIProgram

    if isinstance(Xis, np.ndarray) and Xis.ndim == 2:
        Xis = [Xis]
    Xis = [np.atleast_2d(np.asarray(X, dtype=float)) for X in Xis]
    N = Xis[0].shape[0]
    if any(X.shape != (N, N) for X in Xis):
        raise DimensionError(f"Xi: expected square matrices of one size, got {[X.shape for X in Xis]}")
    if not 0 < n_state < N:
        raise ValueError(f"n_state: expected 1..{N - 1}, got {n_state}")
    prog = LMIProgram("2D Lyapunov test (30)")
    if block_diagonal:
        prog.symmetric("S1", n_state)
        prog.symmetric("S2", N - n_state)

        def S(v, o):
            return o.block([[v.S1, o.zeros(n_state, N - n_state)], [o.zeros(N - n_state, n_state), v.S2]])
    else:
        prog.symmetric("S", N)

        def S(v, o):
            return v.S
    for i, X in enumerate(Xis):
        prog.lmi(f"(30) at Xi[{i}]", lambda v, o, X=X: o.sym([[-S(v, o), o.mm(o.c(X).T, S(v, o))], [-S(v, o)]]))
    prog.positive("S > 0", S)
    prog.bound("S <= I", S, 1.0)
    try:
        sol = prog.solve(solver=solver)
    except InfeasibleDesignError:
        return False, 0.0
    return True, sol.certificate.margin


@dataclass(frozen=True)
class StabilityReport:
    """Stability along the trial of one set of gains, nominally and over the uncertainty set."""

    law: str
    radius: float
    nominal: PointAnalysis
    points: tuple
    lyapunov_nominal: tuple
    lyapunov_vertices: tuple | None
    checks: dict = field(default_factory=dict)

    @property
    def worst(self):
        """The realisation with the largest ``max_rho_G`` (state instability counts as inf)."""
        return max(self.points, key=lambda pt: (pt.state_radius >= 1, pt.max_rho_G))

    @property
    def stable(self):
        """Stable along the trial at every point analysed."""
        return all(pt.stable for pt in self.points)

    def summary(self):
        w = self.worst
        lines = [f"{self.law} law, radius {self.radius:g}:",
                 f"  nominal: rho(A) = {self.nominal.state_radius:.4f}, rho(D) = {self.nominal.pass_radius:.4f},"
                 f" max rho(G) = {self.nominal.max_rho_G:.4f}, max |G| = {self.nominal.max_gain_G:.4f}"
                 f" -> {'stable' if self.nominal.stable else 'NOT stable'} along the trial",
                 f"  Lyapunov (30), block-diagonal S: nominal {'feasible' if self.lyapunov_nominal[0] else 'infeasible'}"]
        if self.radius > 0:
            lines.append(
                f"  over the uncertainty set ({len(self.points)} frozen kappa in [-{self.radius:g}, {self.radius:g}]):"
                f" worst kappa = {w.kappa:+.3f}: rho(A) = {w.state_radius:.4f}, max rho(G) = {w.max_rho_G:.4f}"
                f" -> {'stable' if self.stable else 'NOT stable'}")
            if self.lyapunov_vertices is not None:
                lines.append(f"  Lyapunov (30) with one S for both vertices: "
                             f"{'feasible' if self.lyapunov_vertices[0] else 'infeasible'}")
        return "\n".join(lines)


def stability_along_trial(process, gains, *, radius=None, grid=21, frequencies=2048, lyapunov=True):
    """Analyse stability along the trial of any gains: spectral, frequency and LMI tests.

    Parameters
    ----------
    process : BatchProcess
    gains : IndirectGains or DirectGains (or a design result carrying ``.gains``)
    radius : float, optional
        Uncertainty radius to analyse over (default the process's own; 0: nominal only).
    grid : int
        Number of frozen kappa values on [-radius, radius] (vertices always included).
    lyapunov : bool
        Also run the LMI test (30) (needs PICOS).

    Returns
    -------
    StabilityReport

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding()
    >>> rep = ilc.stability_along_trial(proc, ilc.cases.paper_gains(1, "indirect"), radius=0)
    >>> rep.nominal.stable
    True
    """
    g = getattr(gains, "gains", gains)
    law = "indirect" if isinstance(g, IndirectGains) else "direct"
    r = process.radius if radius is None else float(radius)
    if r < 0 or not np.isfinite(r):
        raise ValueError(f"radius: expected a finite number >= 0, got {radius}")
    if r > 0 and process.uncertainty is None:
        raise ValueError("radius: this process has no uncertainty description")
    kappas = [0.0] if r == 0 else sorted(set(np.round(np.concatenate(
        [[-r, 0.0, r], np.linspace(-r, r, as_int("grid", grid, minimum=2))]), 14)))
    pts = []
    nominal = None
    for k in kappas:
        rp = repetitive_form(process, g, k)
        pt = analyse_xi(rp.A, rp.B, rp.C, rp.D, rp.Bw, rp.Dw, frequencies=frequencies, kappa=k)
        pts.append(pt)
        if k == 0:
            nominal = pt
    n_state = repetitive_form(process, g).n_state
    lyap_nom = lyapunov_test(repetitive_form(process, g).Xi, n_state) if lyapunov else (None, None)
    lyap_v = None
    if lyapunov and r > 0:
        lyap_v = lyapunov_test([repetitive_form(process, g, -r).Xi, repetitive_form(process, g, r).Xi], n_state)
    return StabilityReport(law=law, radius=r, nominal=nominal, points=tuple(pts),
                           lyapunov_nominal=lyap_nom, lyapunov_vertices=lyap_v)


def lifted_map(process, gains, kappa=0.0):
    """The trial-to-trial error map over one finite trial as a matrix: ``e_k+1 = G_T e_k``.

    ``G_T`` is the lower-triangular Toeplitz matrix of the Markov parameters of
    ``G(z)`` (``D`` on the diagonal), exact for a Delta repeated on every trial and
    no disturbance change; samples ``t = 0..alpha``.
    """
    g = getattr(gains, "gains", gains)
    rp = repetitive_form(process, g, kappa)
    if rp.D.shape != (1, 1):
        raise DimensionError(f"lifted_map: implemented for one output, got {rp.D.shape[0]}")
    T = process.samples
    h = np.empty(T)
    h[0] = rp.D[0, 0]
    x = rp.B[:, 0].copy()
    for i in range(1, T):
        h[i] = (rp.C @ x)[0]
        x = rp.A @ x
    idx = np.subtract.outer(np.arange(T), np.arange(T))
    return np.where(idx >= 0, h[np.clip(idx, 0, None)], 0.0)


def finite_trial_convergence(process, gains, kappa=0.0):
    """Convergence over the finite trial length (the lifted view).

    Returns ``(spectral_radius, norm)`` of :func:`lifted_map`: the error converges
    from trial to trial iff the spectral radius (= ``|D|``) is below 1, and
    monotonically in l2 iff the norm is below 1. Stability along the trial is the
    stronger, trial-length-independent property; its ``max |G(e^jw)|`` bounds this norm.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> rho, norm = ilc.repetitive.finite_trial_convergence(
    ...     ilc.cases.injection_molding(), ilc.cases.paper_gains(1, "indirect"))
    >>> bool(rho < 1 and norm < 1)
    True
    """
    G = lifted_map(process, gains, kappa)
    return float(np.max(np.abs(np.diag(G)))), float(np.linalg.norm(G, 2))
