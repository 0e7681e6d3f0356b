"""Stability along the trial of any ILC law (designed or published), nominally and over the uncertainty set.

For a law's repetitive process (28)/(63) (:meth:`repetitive_form` of the law), stability
along the trial holds iff ``rho(A) < 1``, ``rho(D) < 1`` and ``rho(G(e^jw)) < 1`` for all
w, ``G(z) = C (zI - A)^-1 B + D`` (the trial-to-trial error map). The 2D Lyapunov test (30)
(:mod:`ilc_control.analysis.lyapunov`) needs a block-diagonal ``S = diag(S_state, S_pass)``
(ERRATA A5): with a full S it only proves ``rho(Xi) < 1``.

Everything is evaluated nominally and over the uncertainty set: the frozen
``Delta = kappa I`` of :func:`ilc_control.model.uncertainty.kappa_grid` (vertices included).
These are statements about the paper's delay-free model, the one the LMIs certify.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_int, as_positive_float, as_real
from ..laws import DirectLaw, IndirectLaw, as_law
from ..model import kappa_grid
from .lyapunov import lyapunov_test

__all__ = ["stability_along_trial", "analyse_xi", "finite_trial_convergence", "PointAnalysis",
           "StabilityReport", "TrialConvergence", "trial_convergence"]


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
    def stable(self) -> bool:
        return bool(self.state_radius < 1 and self.pass_radius < 1 and self.max_rho_G < 1)


def _freq_responses(A, B, C, D, w):
    """``G(e^jw)`` at every w, through the complex Schur form ``A = U T U^H``: one back substitution
    per state, vectorised over frequencies (O(n^2) per frequency instead of a solve; unitary, so as
    accurate as the solves; the modal form is not usable here, the delay registers make A defective)."""
    import scipy.linalg

    z = np.exp(1j * w)
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(complex), (w.size,) + D.shape).copy()
    T, U = scipy.linalg.schur(A.astype(complex), output="complex")
    b = U.conj().T @ B
    X = np.empty((w.size, n, B.shape[1]), dtype=complex)
    for i in range(n - 1, -1, -1):          # (zI - T) X = b, T upper triangular
        rhs = b[i][None, :] + np.einsum("j,fjm->fm", T[i, i + 1:], X[:, i + 1:, :])
        X[:, i, :] = rhs / (z - T[i, i])[:, None]
    return np.einsum("pi,fim->fpm", C @ U, X) + D[None]


def _norm2(M: np.ndarray) -> np.ndarray:
    """The largest singular value of every matrix in a stack ``(..., p, m)``.

    ``sqrt(lambda_max(M^H M))`` on the smaller side: a sum of squares for a row or a column, the
    closed-form eigenvalue of a 2 x 2 Hermitian matrix, else a batched ``eigvalsh``. Measured
    30x faster than ``np.linalg.norm(M, 2, axis=(-2, -1))`` (one SVD per matrix) for 2 x 2 stacks."""
    if M.shape[-2] < M.shape[-1]:
        M = np.swapaxes(M, -1, -2)
    k = M.shape[-1]
    if k == 1:
        return np.sqrt(np.sum(np.abs(M[..., 0]) ** 2, axis=-1))
    gram = np.einsum("...ij,...ik->...jk", M.conj(), M)
    if k == 2:
        a, d = gram[..., 0, 0].real, gram[..., 1, 1].real
        b2 = np.abs(gram[..., 0, 1]) ** 2
        return np.sqrt((a + d) / 2 + np.sqrt(((a - d) / 2) ** 2 + b2))
    return np.sqrt(np.maximum(np.linalg.eigvalsh(gram)[..., -1], 0.0))


def _solve(M: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``M^-1 H`` for a stack of square M: Cramer's rule for 2 x 2 (a batched LAPACK call per
    matrix costs more than the arithmetic), ``np.linalg.solve`` otherwise."""
    if M.shape[-1] != 2:
        return np.linalg.solve(M, np.broadcast_to(H, M.shape[:-2] + H.shape[-2:]))
    a, b, c, d = M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1]
    det = a * d - b * c
    h0, h1 = H[..., 0, :], H[..., 1, :]
    return np.stack([(d[..., None] * h0 - b[..., None] * h1) / det[..., None],
                     (a[..., None] * h1 - c[..., None] * h0) / det[..., None]], axis=-2)


def analyse_xi(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, Bw: np.ndarray | None = None,
               Dw: np.ndarray | None = None, *, frequencies: int = 2048, kappa: float = 0.0) -> PointAnalysis:
    """Stability-along-the-trial measures of ``Xi = [[A, B], [C, D]]``."""
    w = np.linspace(0.0, np.pi, as_int("frequencies", frequencies, minimum=8))
    rhoA = float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0
    rhoD = float(np.max(np.abs(np.linalg.eigvals(D))))
    if rhoA >= 1:
        return PointAnalysis(kappa, rhoA, rhoD, np.inf, np.inf, np.inf, np.inf)
    G = _freq_responses(A, B, C, D, w)
    rhoG = np.max(np.abs(np.linalg.eigvals(G)), axis=-1)
    gainG = _norm2(G)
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
            h2d = float(np.max(_norm2(_solve(Mt, H[None]))))
    return PointAnalysis(kappa, rhoA, rhoD, float(rhoG.max()), float(gainG.max()),
                         float(gainG[0]), h2d)


@dataclass(frozen=True)
class StabilityReport:
    """Stability along the trial of one set of gains, nominally and over the uncertainty set."""

    law: str
    radius: float
    nominal: PointAnalysis
    points: tuple
    lyapunov_nominal: tuple
    lyapunov_vertices: tuple | None

    @property
    def worst(self) -> PointAnalysis:
        """The realisation with the largest ``max_rho_G`` (state instability counts as inf)."""
        return max(self.points, key=lambda pt: (pt.state_radius >= 1, pt.max_rho_G))

    @property
    def stable(self) -> bool:
        """Stable along the trial at every point analysed."""
        return all(pt.stable for pt in self.points)

    def to_dict(self) -> dict:
        """The measures the reproduction records, as plain numbers."""
        w, nom = self.worst, self.nominal
        return {"radius": self.radius,
                "nominal": {"state_radius": nom.state_radius, "pass_radius": nom.pass_radius,
                            "max_rho_G": nom.max_rho_G, "max_gain_G": nom.max_gain_G,
                            "hinf_2d": nom.hinf_2d, "stable": nom.stable},
                "worst": {"kappa": w.kappa, "state_radius": w.state_radius, "max_rho_G": w.max_rho_G,
                          "stable": w.stable},
                "stable_over_uncertainty_set": self.stable}

    def summary(self) -> str:
        """A few lines of text: the nominal measures, the worst point, the Lyapunov tests."""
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


def stability_along_trial(process: Any, gains: Any, *, radius: float | None = None, grid: int = 21,
                          frequencies: int = 2048, lyapunov: bool = True, model: str = "delay_free") -> StabilityReport:
    """Analyse stability along the trial of any gains: spectral, frequency and LMI tests.

    Parameters
    ----------
    process : BatchProcess
    gains : IndirectLaw or DirectLaw, or a design result carrying one
    radius : float, optional
        Uncertainty radius to analyse over (default the process's own; 0: nominal only).
    grid : int
        Number of frozen kappa values on [-radius, radius] (vertices always included).
    lyapunov : bool
        Also run the LMI test (30) (needs PICOS).
    model : {"delay_free", "causal"}
        The paper's repetitive process (28)/(63) (default), or that of the loop that runs;
        :func:`ilc_control.certify` gives the certificate for the whole uncertainty set.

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
    law = as_law(gains, (IndirectLaw, DirectLaw)).check(process)
    r = process.radius if radius is None else as_positive_float("radius", radius, allow_zero=True)
    if r < 0 or not np.isfinite(r):
        raise ValueError(f"radius: expected a finite number >= 0, got {radius}")
    if r > 0 and process.uncertainty is None:
        raise ValueError("radius: this process has no uncertainty description")
    pts = []
    nominal = None
    for k in kappa_grid(r, as_int("grid", grid, minimum=2)):
        rp = law.repetitive_form(process, k, model=model)
        pt = analyse_xi(rp.A, rp.B, rp.C, rp.D, rp.Bw, rp.Dw, frequencies=frequencies, kappa=k)
        pts.append(pt)
        if k == 0:
            nominal = pt
    Xi0 = law.repetitive_form(process, model=model)
    lyap_nom = lyapunov_test(Xi0.Xi, Xi0.n_state) if lyapunov else (None, None)
    lyap_v = None
    if lyapunov and r > 0:
        lyap_v = lyapunov_test([law.repetitive_form(process, -r, model=model).Xi,
                                law.repetitive_form(process, r, model=model).Xi], Xi0.n_state)
    assert nominal is not None   # kappa = 0 is always on the grid
    return StabilityReport(law=law.KIND, radius=r, nominal=nominal, points=tuple(pts),
                           lyapunov_nominal=lyap_nom, lyapunov_vertices=lyap_v)


def finite_trial_convergence(process: Any, gains: Any, kappa: float = 0.0) -> tuple[float, float]:
    """Convergence over the finite trial length (the lifted view).

    Returns ``(spectral_radius, norm)`` of the law's lifted map: the error converges
    from trial to trial iff the spectral radius (= ``|D|``) is below 1, and
    monotonically in l2 iff the norm is below 1. Stability along the trial is the
    stronger, trial-length-independent property; its ``max |G(e^jw)|`` bounds this norm.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> rho, norm = ilc.finite_trial_convergence(
    ...     ilc.cases.injection_molding(), ilc.cases.paper_gains(1, "indirect"))
    >>> bool(rho < 1 and norm < 1)
    True
    """
    law = as_law(gains, (IndirectLaw, DirectLaw)).check(process)
    rp = law.repetitive_form(process, as_real("kappa", kappa))
    G = rp.lifted(process.samples)
    # block lower-triangular with the same diagonal block D: its eigenvalues are those of D
    return float(np.max(np.abs(np.linalg.eigvals(rp.D)))), float(np.linalg.norm(G, 2))


@dataclass(frozen=True)
class TrialConvergence:
    """How the error of a finite trial evolves from trial to trial, ``e_k+1 = G_T e_k`` (no disturbance change).

    ``asymptotic``: the spectral radius of ``G_T`` (``= rho(D)``, the trial length being finite)
    is below 1: the error converges, however long it takes; ``monotone``: ``||G_T|| < 1``, the
    error shrinks in l2 on every trial; ``peak_growth``: the largest ``||G_T^k||`` over
    ``k = 1..trials``, a bound on how much the error can grow on the way, reached at
    ``peak_trial``. Spectral stability along the trial is asymptotic too: a loop can grow
    by many orders of magnitude first.
    """

    kappa: float
    model: str
    spectral_radius: float
    norm: float
    peak_growth: float
    peak_trial: int
    trials: int

    @property
    def asymptotic(self) -> bool:
        return self.spectral_radius < 1

    @property
    def monotone(self) -> bool:
        return self.norm < 1

    @property
    def verdict(self) -> str:
        """``"converges monotonically"``, ``"converges after growing ..."`` or ``"diverges"``."""
        if not self.asymptotic:
            return "diverges"
        if self.monotone:
            return "converges monotonically"
        return (f"converges, after the error grows by up to {self.peak_growth:.3g} times"
                f" (trial {self.peak_trial} of the {self.trials} examined)")


def trial_convergence(process: Any, gains: Any, *, kappa: float = 0.0, model: str = "delay_free",
                      trials: int = 50) -> TrialConvergence:
    """Asymptotic and monotone convergence, and the transient growth bound, of a learning law.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> c = ilc.trial_convergence(ilc.cases.injection_molding(), ilc.cases.paper_gains(2, "direct"), kappa=0.5)
    >>> c.asymptotic, c.monotone, c.peak_growth > 1e4
    (True, False, True)
    """
    law = as_law(gains, (IndirectLaw, DirectLaw)).check(process)
    trials = as_int("trials", trials, minimum=1)
    kappa = as_real("kappa", kappa)
    rp = law.repetitive_form(process, kappa, model=model)
    G = rp.lifted(process.samples)
    power = np.eye(G.shape[0])
    peak, at = 0.0, 0
    for k in range(1, trials + 1):
        power = G @ power
        g = float(np.linalg.norm(power, 2))
        if g > peak:
            peak, at = g, k
        if not np.isfinite(g):
            break
    return TrialConvergence(kappa=float(kappa), model=model, spectral_radius=float(np.max(np.abs(np.linalg.eigvals(rp.D)))),
                            norm=float(np.linalg.norm(G, 2)), peak_growth=peak, peak_trial=at, trials=trials)
