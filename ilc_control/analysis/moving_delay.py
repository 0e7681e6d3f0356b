"""Along the trial under a delay that moves within it (``delay_varies="sample"``): a sector test.

A plant whose delay ``d(t)`` may take any value of the range at every sample reads ``u(t - d(t))``.
With the range's delays ``d_0 < d_1 < .. < d_n`` (consecutive integers) this is

    u(t - d(t)) = u(t - d_0) + sum_i s_i(t) w_i(t),   w_i(t) = u(t - d_i - 1) - u(t - d_i),   s_i(t) = [d(t) > d_i],

the loop at the shortest delay with one channel per consecutive difference of the register, each closed
through a gain ``s_i(t)`` that is 0 or 1. Lifted over one trial (the controller blind before ``t = 0`` and
silent at the end, as :func:`~ilc_control.laws.phases.setpoint_map` builds it), the map of the learnt
profile from one trial to the next is a linear fractional transformation of the stacked gains,
``M(s) = M0 + U S (I - H S)^-1 V``, exact for every delay sequence.

Every ``s_i(t)`` in ``{0, 1}`` lies in the sector ``[0, 1]``: ``p_i(t) = s_i(t) w_i(t)`` has
``<p_i(t), w_i(t) - p_i(t)> >= 0``, and on a real sequence it is 0. The gains are also ordered: a delay
above ``d_j`` is above ``d_i`` for ``i < j``, so ``s_j(t) (1 - s_i(t)) = 0`` and ``<p_j(t), w_i(t) -
p_i(t)> = 0`` on every sequence, a form that vanishes and takes a multiplier ``mu_o`` of either sign (one
for every pair and sample). So if, for multipliers ``lambda_i >= 0`` and ``mu_o``,

    X = [M0 U]' [M0 U] - diag(I, 0) + sum_i lambda_i <p_i, w_i - p_i> + mu_o sum_{i<j} <p_j, w_i - p_i> < 0,

then for every sequence ``|M v|^2 - |v|^2`` is at most ``mu |v|^2``, ``mu`` the largest eigenvalue of
``X``'s Schur complement on ``v`` (the largest the form reaches over ``p``, below 0), and ``||M(s)||_2 <=
sqrt(1 + mu) < 1`` (the S-procedure, the multipliers constant over the trial).
One norm for every sequence: the learnt profile contracts whatever the delay does within each trial and
from one trial to the next. The multipliers are searched: one common ``lambda`` on a grid of its log, then
that value with ``mu_o`` and, at a radius, ``Delta``'s by Kelley's cutting planes in a trust box. ``mu`` is a
supremum of forms affine in the multipliers, so it is convex in them and the form at its maximiser is a
plane below it everywhere: each evaluation adds one, and a linear programme over the planes proposes the
next point (Kelley, J. SIAM 8(4), 1960; the trust box as in bundle methods). The verdict is ``mu`` at the
multipliers found, with ``-X`` positive definite, confirmed by Cholesky factorisations of both of its Schur
parts. No SDP is solved.

The sector alone holds patterns no delay gives (``s = (0, 1, 0)``: ``u(t - d_0) - u(t - d_0 - 1) +
u(t - d_0 - 2)``); the order's term rules them out, and on the case study it took the test from learning
gains of a tenth of the inverse static gain to a fifth at tau 4, with bounds 0.2-1.8 % above the largest
norm of 150 sequences drawn (``benchmarks/RESULTS.md``). It still needs a loop detuned well below the range's (the
learning filter's own norm is close to 1). At a radius the channel of the norm-bounded ``Delta(t)`` is
lifted beside the delay's (the plant's ``dB`` acting on the input it receives), and its ball
``|p_D| <= r |q_D|``, summed over the trial, takes one more multiplier, as the lifted small-gain test does.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.linalg import eigh, solve_triangular
from scipy.linalg.lapack import dpotrf

from .._blas import blas_threads_limited
from .._validation import as_positive_float
from ..laws import DirectLaw, IndirectLaw
from ..laws.phases import phase_loops
from .cutting_planes import cutting_planes
from .delay import CONTRACTION_TOL, filter_matrix, update_matrix

__all__ = ["MovingDelayTest", "moving_delay_test"]     # the range design imports moving_delay_channel, _holds by name


@dataclass(frozen=True)
class MovingDelayTest:
    """The verdict of :func:`moving_delay_test`: ``certified`` when ``largest`` (``mu`` of the module's text at
    ``multipliers``, the sector's and ``Delta``'s, and ``ordering``, the order's ``mu_o``; infinite where ``-X``
    on ``p`` has no Cholesky factor) is below ``-CONTRACTION_TOL``, confirmed; then ``bound = sqrt(1 +
    largest)`` bounds ``||M||_2`` for every delay sequence."""

    certified: bool
    largest: float
    multipliers: np.ndarray = field(repr=False)
    ordering: float = 0.0

    @property
    def bound(self) -> float | None:
        return float(np.sqrt(1.0 + self.largest)) if self.certified else None

    @property
    def bound_text(self) -> str:
        """``bound`` to four digits, or seven where four would round a bound below 1 up to 1.0000 (a
        certificate by a hair); "none" where the test fails."""
        b = self.bound
        return "none" if b is None else f"{b:.4f}" if round(b, 4) < 1 else f"{b:.7f}"


def moving_delay_channel(process: Any, law: Any, uncertain: bool = False,
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, int]:
    """``(M0, U, V, H, n, kq)``: the learnt profile's map at the shortest delay of ``process.delays`` and the
    channels of the register's consecutive differences lifted over the trial (``p`` in, ``w`` out; ``n``
    differences, each ``m`` inputs wide, sample-major), so that a sequence's map is
    ``M0 + U S (I - H S)^-1 V`` with ``S`` its gains (see the module's text). ``uncertain``: the channel
    of the norm-bounded ``Delta`` appended after them (``kq`` rows and columns, ``p_D(s) = Delta(s) q_D(s)``,
    the plant's ``dB`` acting on the input it receives, ``u(t - d_0) + p(t)``); ``kq`` is 0 without."""
    # one function: the lifted maps are built sample by sample over a dozen shared arrays and slices; split,
    # each piece would take them all
    from ..laws.causal import uncertainty_of

    delays = process.delays
    T, p = process.samples, process.n_outputs
    n_state, m = process.B.shape
    R = max(delays[-1], law.tau)
    phases = {d: phase_loops(process, law, d, register=R) for d in delays}
    tau_c = phases[delays[0]][3]
    ph: dict[int, tuple[Any, Any, Any]] = {d: v[:3] for d, v in phases.items()}     # within, before, after
    base = ph[delays[0]]
    loop = base[0]
    nx = loop.A.shape[0]
    Bp = np.zeros((nx, m))
    Bp[:n_state] = process.B                     # the plant's input column: where the delays' loops differ
    nd = len(delays) - 1
    nv, S = loop.Bw.shape[1], T + tau_c          # samples -tau_c .. T - 1: the commands issued before t = 0
    nq = loop.D0.shape[1] if uncertain else 0
    Fb = uncertainty_of(process)[2]
    kd = S * nd * m
    cols = T * nv + kd + S * nq
    # per phase, w(s) = Cw Z + Dw (the sample's v column): w_i(s) = u(s - d_i - 1) - u(s - d_i), the
    # register's outputs of consecutive delays, stacked
    Cw = [np.vstack([ph[a][k].Cv - ph[b][k].Cv for b, a in zip(delays[:-1], delays[1:])]) for k in range(3)]
    Dw = [np.vstack([ph[a][k].Dv - ph[b][k].Dv for b, a in zip(delays[:-1], delays[1:])]) for k in range(3)]
    BpP = np.tile(Bp, (1, nd))                   # p(s) = sum_i p_i(s) enters the plant's input
    FbP = np.tile(Fb, (1, nd)) if nq else None
    Z, Znext = np.zeros((nx, cols)), np.zeros((nx, cols))
    Y, Out = np.zeros((T * p, cols)), np.zeros((kd + S * nq, cols))
    # a sample's state depends on the set-point's columns before its own and the channels' before its own: the
    # products run on those alone (the rest are zero), and the sample's new columns are written, not multiplied
    for i, s in enumerate(range(-tau_c, T)):
        k = 1 if s < 0 else 2 if s >= T - tau_c else 0
        Lc = base[k]
        cv = slice((s + tau_c) * nv, (s + tau_c + 1) * nv) if s + tau_c < T else None
        cp = slice(T * nv + i * nd * m, T * nv + (i + 1) * nd * m)
        act = [slice(0, min(s + tau_c, T) * nv), slice(T * nv, cp.start)] + ([slice(T * nv + kd, T * nv + kd + i * nq)]
                                                                             if nq else [])
        rows = slice(i * nd * m, (i + 1) * nd * m)
        if s >= 0:
            for a in act:
                Y[s * p:(s + 1) * p, a] = loop.C @ Z[:, a]
        for a in act:
            Out[rows, a] = Cw[k] @ Z[:, a]
        if cv is not None:
            Out[rows, cv] = Dw[k]
        for a in act:
            Znext[:, a] = Lc.A @ Z[:, a]
        if cv is not None:
            Znext[:, cv] = Lc.Bw
        Znext[:, cp] = BpP
        if nq:
            cq = slice(T * nv + kd + i * nq, T * nv + kd + (i + 1) * nq)
            qrows = slice(kd + i * nq, kd + (i + 1) * nq)
            # as lifted_uncertainty, and the input's move p(s) seen by dB too
            for a in act:
                Out[qrows, a] = Lc.F @ Z[:, a]
            if cv is not None:
                Out[qrows, cv] = loop.G
            Out[qrows, cp] = FbP
            Znext[:, cq] = Lc.D0
        Z, Znext = Znext, Z          # the older buffer's columns are all among the next sample's written ones
    G0, Gp, V, H = Y[:, :T * nv], Y[:, T * nv:], Out[:, :T * nv], Out[:, T * nv:]
    Lam, Q = update_matrix(law, T, p), filter_matrix(law, T, p)
    return Q - Q @ Lam @ G0, -Q @ Lam @ Gp, V, H, nd, S * nq


def moving_delay_test(process: Any, law: Any, radius: float = 0.0, tol: float = CONTRACTION_TOL) -> MovingDelayTest:
    """The sector test of the module's text: one norm, ``||M||_2 <= bound < 1``, that the learnt profile's
    map contracts for every delay sequence of ``process.delays`` within and between the trials; at a
    ``radius``, for every ``Delta(t)`` with ``||Delta(t)|| <= radius`` too (its channel lifted over the trial
    beside the delay's, the ball ``|p_D| <= radius |q_D|`` summed over the trial with one more multiplier,
    as :func:`~ilc_control.analysis.lifted_small_gain` takes it).

    Examples
    --------
    The paper's Case 1 loop with its feedback at a tenth and its observer at half, built for delay 3, and a
    slow learning (a tenth of the inverse static gain, filter pole 0.9) over the delays 3..6:

    >>> import dataclasses, ilc_control as ilc
    >>> proc = dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6), delay_varies="sample")
    >>> law = ilc.IndirectLaw(L=[[0.6881], [-0.45425]], K1=[[0.10637]], K2=[[-0.00048, -0.05203]],
    ...                       K3=[[0.0753]], K4=[[0.0]], tau=3, filter_pole=0.9, error_lead=1)
    >>> test = ilc.analysis.moving_delay_test(proc, law)
    >>> test.certified, test.bound < 1
    (True, True)
    """
    if not isinstance(law, (IndirectLaw, DirectLaw)):
        raise TypeError(f"law: expected an IndirectLaw or DirectLaw, got {type(law).__name__}")
    if len(process.delays) < 2:
        raise ValueError(f"process: it states one delay ({process.tau}); a moving delay needs tau_range=(lo, hi)")
    r = as_positive_float("radius", radius, allow_zero=True)
    if r > 0 and process.uncertainty is None:
        raise ValueError(f"radius: the process states no uncertainty, so only radius 0 is defined; got {r:g}")
    # one BLAS thread: about a hundred factorisations of a few hundred rows, no faster on more
    with blas_threads_limited(1):
        return _test(process, law, tol, r=r)


def _holds(process: Any, law: Any) -> MovingDelayTest:
    """:func:`moving_delay_test` stopped at the first multipliers that certify: whether it holds (the range search)."""
    with blas_threads_limited(1):
        return _test(process, law, CONTRACTION_TOL, first=True)


def _test(process: Any, law: Any, tol: float, first: bool = False, r: float = 0.0) -> MovingDelayTest:
    """:func:`moving_delay_test`; ``first``: stop at the first multipliers that certify (the bound is then
    looser; the range search asks only whether the test holds); ``r``: the radius of ``Delta`` (its ball
    ``|p_D| <= r |q_D|`` over the trial, one more multiplier)."""
    # one function: the test matrix's blocks are formed once here and read by the search's closure, which
    # runs about a hundred times
    M0, U, V, H, nd, kq = moving_delay_channel(process, law, uncertain=r > 0)
    n, k, m = M0.shape[0], V.shape[0], process.B.shape[1]
    kd = k - kq
    Avv, Apv, App = M0.T @ M0 - np.eye(n), U.T @ M0, U.T @ U
    r2 = r * r
    Vq, Hq = V[kd:], H[kd:]
    VqVq, HqVq, HqHq = r2 * Vq.T @ Vq, r2 * Hq.T @ Vq, r2 * Hq.T @ Hq
    which = np.tile(np.repeat(np.arange(nd), m), kd // (nd * m))
    diag_p, diag_v = np.diag_indices(k), np.diag_indices(n)
    nm = nd + (1 if kq else 0)                  # the multipliers: one a difference, one for Delta
    Opp, Opv = _ordering(H, V, which, nd)

    def wall(N: np.ndarray, c: np.ndarray, j: int) -> tuple[float, np.ndarray]:
        # the failed factorisation's leading block: u = [-N11^-1 N1j; 1] has u' N u = the pivot that failed
        u = np.zeros(k)
        u[j - 1] = 1.0
        if j > 1:
            y = solve_triangular(c[:j - 1, :j - 1], N[:j - 1, j - 1], lower=True, check_finite=False)
            u[:j - 1] = -solve_triangular(c[:j - 1, :j - 1], y, lower=True, trans="T", check_finite=False)
        ud = u[:kd]
        a = [float(ud @ ud - ud @ (H[:kd] @ u))]
        if kq:
            a.append(float(u[kd:] @ u[kd:] - u @ (HqHq @ u)))
        a.append(-float(u @ (Opp @ u)))
        return float(u @ (N @ u)), np.array(a)

    def largest(z: Any, slope: bool = False) -> Any:
        """The largest eigenvalue of X's Schur complement on ``v`` (the largest growth of ``|M v|^2 - |v|^2``
        over ``p``, per ``|v|^2``: convex in the multipliers), and whether both Cholesky factorisations held;
        ``z``: the log-multipliers, then the ordering's multiplier over the first difference's. ``slope``:
        also a subgradient in the multipliers themselves (the differences' common one, Delta's where there is
        one, the ordering's): at the top eigenvector ``v`` and the ``p`` that maximises the form there, each
        multiplier's form, which bounds the value from below everywhere (it is a supremum of such forms);
        where ``-X`` on ``p`` is not definite, instead ``(h, a)``: a ``u`` with ``h = u' N u <= 0``
        (``wall``) and the slopes ``a`` of that form, affine in the multipliers, which must be positive
        wherever the value is finite."""

        z = np.asarray(z, dtype=float)
        x = np.exp(z[:nm])
        lam, mu = x[which], (x[nd] if kq else 0.0)
        order = z[nm] * x[0]
        LH = np.zeros((k, k))
        LH[:kd] = lam[:, None] * H[:kd]
        N = LH + LH.T                                   # -X on p, less tol: must be positive definite
        N *= -0.5
        N -= App
        N[diag_p] += np.concatenate([lam, np.full(kq, mu)]) - tol
        if kq:
            N -= mu * HqHq
        if order:
            N -= order * Opp
        c, info = dpotrf(N.T, lower=1, clean=0)        # N is symmetric: its transpose is Fortran-ordered
        if info != 0:
            return (np.inf, False, wall(N, c, info)) if slope else (np.inf, False)
        Xpv = Apv.copy()
        Xpv[:kd] += 0.5 * lam[:, None] * V[:kd]
        if order:
            Xpv += order * Opv
        Sv = Avv.copy()
        if kq:
            Xpv += mu * HqVq
            Sv += mu * VqVq
        Y = solve_triangular(c, Xpv, lower=True, check_finite=False)
        Sv += Y.T @ Y
        Sv = (Sv + Sv.T) / 2
        if slope:
            w, vec = eigh(Sv, subset_by_index=[n - 1, n - 1], check_finite=False)
            top, v = float(w[0]), vec[:, 0]
            pv = solve_triangular(c, Y @ v, lower=True, trans="T", check_finite=False)    # N^-1 Xpv v
            pd = pv[:kd]
            g = [float(pd @ (V[:kd] @ v + H[:kd] @ pv) - pd @ pd)]
            if kq:
                q = Vq @ v + Hq @ pv
                g.append(float(r2 * (q @ q) - pv[kd:] @ pv[kd:]))
            g.append(float(pv @ (Opp @ pv) + 2.0 * pv @ (Opv @ v)))
        else:
            top = float(np.linalg.eigvalsh(Sv)[-1])
        ok = False
        if top < -tol:
            Sv *= -1
            Sv[diag_v] -= tol
            ok = dpotrf(Sv.T, lower=1, clean=0)[1] == 0
        return (top, ok, np.array(g)) if slope else (top, ok)

    z = _search(largest, nm, bool(kq), nd > 1, first)
    top, ok = largest(z)
    return MovingDelayTest(bool(ok), top, np.exp(z[:nm]), float(z[nm] * np.exp(z[0])))


def _ordering(H: np.ndarray, V: np.ndarray, which: np.ndarray, nd: int) -> tuple[np.ndarray, np.ndarray]:
    """The test matrix's term of the delays' order, on ``p`` and between ``p`` and ``v``: a delay above
    ``d_j`` is above ``d_i`` for ``i < j``, so ``s_j(t) (1 - s_i(t)) = 0`` and ``<p_j(t), w_i(t) - p_i(t)> =
    0`` on every sequence (``w = V v + H p``): summed over the samples and the pairs, a form that vanishes,
    with a multiplier of either sign. It rules out the sector's patterns no delay gives (``s = (0, 1, 0)``)."""
    k, n = H.shape[0], V.shape[1]
    T, Pv = np.zeros((k, k)), np.zeros((k, n))
    rows = [np.flatnonzero(which == i) for i in range(nd)]
    for i in range(nd):
        for j in range(i + 1, nd):
            T[rows[j]] += H[rows[i]]                    # p_j(t) against w_i(t) - p_i(t), sample by sample
            T[rows[j], rows[i]] -= 1.0
            Pv[rows[j]] += V[rows[i]]
    return 0.5 * (T + T.T), 0.5 * Pv


def _search(largest: Any, nm: int, delta: bool, pairs: bool, first: bool) -> np.ndarray:
    """The log-multipliers and the ordering's multiplier (last, over the first difference's) ``largest`` is
    least at, as far as the search goes. On the case study the best multipliers of the differences are equal
    to 0.01 in log and each its own moved the value by at most 5e-5 (``benchmarks/RESULTS.md``), so one
    common value is searched: on a grid of its log first, then with the ordering's (``pairs``: a range of
    three delays or more) and ``Delta``'s (``delta``: at a radius) by cutting planes
    (:func:`~ilc_control.analysis.cutting_planes.cutting_planes`):
    the value is convex in the multipliers, and every evaluation gives a plane below it. ``first``: stop at
    the first multipliers that certify (a range search asks only whether the test holds; a gain it rejects
    is then tried smaller), the search shorter."""
    class Found(Exception):
        """Raised where ``first`` and the multipliers certify: the search stops there."""

    def z_of(x: np.ndarray) -> np.ndarray:
        # x: the differences' common multiplier, Delta's, the ordering's
        z = np.r_[np.full(nm, np.log(x[0])), 0.0]
        if delta:
            z[nm - 1] = np.log(x[1])
        if pairs:
            z[nm] = x[-1] / x[0]
        return z

    def value(x: np.ndarray) -> tuple[float, Any]:
        top, ok, g = largest(z_of(x), slope=True)
        if first and ok:
            raise Found(z_of(x))
        if not np.isfinite(top):                    # the wall: (h, its slopes)
            return top, (g[0], g[1] if pairs else g[1][:-1])
        return top, (g if pairs else g[:-1])

    def at(t: float) -> np.ndarray:
        return np.r_[np.exp(t), [np.exp(t)] if delta else [], [0.0] if pairs else []]

    try:
        grid = np.linspace(-8.0, 8.0, 17)
        values = []
        for t in grid:
            top, ok = largest(z_of(at(t)))
            if first and ok:
                raise Found(z_of(at(t)))
            values.append(top)
        t = float(grid[int(np.argmin(values))])
        if min(values) >= 1e300:
            # no common multiplier makes -X positive definite on the differences: the sector loop alone fails
            return z_of(at(t))
        def reach(x: np.ndarray) -> np.ndarray:
            # the scale of each variable: its own multiplier, and the differences' for the ordering's
            return np.r_[x[0], [x[1]] if delta else [], [x[0]] if pairs else []]
        return z_of(cutting_planes(value, at(t), reach, CUTS_FIRST if first else CUTS))
    except Found as stop:
        return np.asarray(stop.args[0], dtype=float)


#: the cutting-plane search's evaluations of the test's value, at most (a range search's ``first`` test, and
#: the test itself)
CUTS, CUTS_FIRST = 40, 30
