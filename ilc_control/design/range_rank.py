"""The range search's judgement of its grid: every learning candidate of one detuned loop, its worst RMS
over the delays after a number of trials, in one pass.

A candidate is a filter pole ``q``, a gain ``k`` (of the inverse static gain ``K0``) and a lead ``l``:
``v_k+1 = Q (v_k + k K0 e_k(t + l))``, ``e_k = r - G_d v_k`` (:mod:`.delay_range`). A trial of every
candidate at every delay is one stacked product ``G_d V`` (BLAS, by blocks of rows that skip the maps'
exact zeros: :func:`_row_blocks`; the floor of this formulation), then the update, compiled: the gather at
``t + l``, the gain and the zero-phase filter (forwards, then backwards) in one loop over the samples.
Written as numpy operations the update took 0.5-0.7 ms a trial, more than the product (``lfilter`` six
times, a gather, an ``einsum``); compiled it takes about 0.12 ms (the direct design over 3..6 at tau 4,
1200 trials: 0.14 s under cProfile, against 0.81 s). Its arithmetic is ``lfilter``'s
(``y = (1 - q) x + q y_prev``, the same two products summed), so the ranking is the numpy formulation's up
to the products' rounding (the blocks sum in another order), and on the case study's eight range designs
the laws returned are the same.
"""

from __future__ import annotations

import numpy as np

from ..sim._jit import kernel_jit

__all__: list[str] = []         # the range search imports these by name


def _worst_rms(poles: tuple[float, ...], K0: np.ndarray, Gs: np.ndarray, r: np.ndarray, trials: int,
               cands: list[tuple[float, int]]) -> np.ndarray:
    """The largest RMS over the delays (``Gs`` stacked) after ``trials`` trials from rest of every filter
    pole and candidate ``(k, lead)`` at once, ``(poles, candidates)``: ``v_k+1 = Q (v_k + k K0 e_k(t + lead))``
    (``Q`` the zero-phase filter of :func:`~ilc_control.analysis.delay.filter_matrix`; the pole 0: none)."""
    nd, n, _ = Gs.shape
    p = K0.shape[0]
    T, C, nq = n // p, len(cands), len(poles)
    NC = nq * C
    # the columns: pole i's candidates at i C .. (i + 1) C
    ks = np.tile(np.array([float(k) for k, _ in cands]), nq)
    leads = np.tile(np.array([int(lead) for _, lead in cands], dtype=np.int64), nq)
    qs = np.repeat(np.asarray(poles, dtype=float), C)
    K = np.ascontiguousarray(K0, dtype=float)
    V = np.zeros((nd, n, NC))
    E = np.empty_like(V)
    x, z = np.empty((T, p, NC)), np.empty((p, NC))
    rr = r[None, :, None]
    blocks = _row_blocks(Gs)
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(trials):
            for r0, r1, c1 in blocks:
                np.matmul(Gs[:, r0:r1, :c1], V[:, :c1], out=E[:, r0:r1])
            np.subtract(rr, E, out=E)
            _learn_step(V.reshape(nd, T, p, NC), E.reshape(nd, T, p, NC), K, ks, leads, qs, x, z)
        E = (rr - Gs @ V)[:, p:]                                    # (57): t = 1..alpha
        worst = np.max(np.sqrt(np.sum(E ** 2, axis=1) / (T - 1)), axis=0)
    return np.where(np.isfinite(worst), worst, np.inf).reshape(nq, C)


#: the stacked product ``G_d V`` in this many blocks of rows, each over the columns its rows reach
ROW_BLOCKS = 6


def _row_blocks(Gs: np.ndarray) -> list[tuple[int, int, int]]:
    """``(r0, r1, c1)``: rows ``r0 .. r1 - 1`` of every map in ``Gs`` are zero beyond column ``c1 - 1``.

    A map is causal up to the law's read-ahead (the command issued at ``j - tau_c`` reads ``v(j)``, a plant
    of delay ``d`` answers from ``j - tau_c + d + 1``): nearly lower triangular. The product of each block
    of rows skips the columns that are zero in all of them, which are exact zeros: about 3/5 of the
    products' work on the case study, 0.37 ms a trial against 0.50 ms for the whole at tau 10."""
    nz = np.any(Gs != 0, axis=0)
    reach = np.where(nz.any(axis=1), nz.shape[1] - np.argmax(nz[:, ::-1], axis=1), 0)   # last column + 1
    edges = np.linspace(0, Gs.shape[1], ROW_BLOCKS + 1).astype(int)
    return [(int(a), int(b), int(max(reach[a:b].max(), 1))) for a, b in zip(edges[:-1], edges[1:]) if b > a]


@kernel_jit(nogil=True)
def _learn_step(V, E, K0, ks, leads, qs, x, z):
    # V, E: (delays, T, p, columns); V <- Q (V + k K0 E(t + lead)) for every column, in place; the columns
    # innermost, as the arrays hold them; x (T, p, columns) and z (p, columns) the work arrays
    nd, T, p, NC = V.shape
    for d in range(nd):
        for t in range(T):
            for a in range(p):
                for c in range(NC):
                    tt = min(t + leads[c], T - 1)
                    s = 0.0
                    for b in range(p):
                        s += K0[a, b] * E[d, tt, b, c]
                    x[t, a, c] = V[d, t, a, c] + s * ks[c]
        _filter_pass(x, z, qs, 0, T, 1)                 # from rest forwards ...
        _filter_pass(x, z, qs, T - 1, -1, -1)           # ... then backwards
        for t in range(T):
            for a in range(p):
                for c in range(NC):
                    V[d, t, a, c] = x[t, a, c]


@kernel_jit(nogil=True)
def _filter_pass(x, z, qs, start, stop, step):
    # z = (1 - q) x + q z over the samples start, start + step, .. (not stop), from rest; pole 0: none
    T, p, NC = x.shape
    for a in range(p):
        for c in range(NC):
            z[a, c] = 0.0
    for t in range(start, stop, step):
        for a in range(p):
            for c in range(NC):
                q = qs[c]
                if q != 0.0:
                    z[a, c] = (1.0 - q) * x[t, a, c] + q * z[a, c]
                    x[t, a, c] = z[a, c]
