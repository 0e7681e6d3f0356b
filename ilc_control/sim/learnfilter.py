"""The learning inside the kernels: the indirect law's PD update of its set-point, the filter ``Q = F^T F``
over the trial, in place; and the direct law's feed-forward it filters (the last trial's command less
``Kd1 x_p``, plus the PD update on the error).

``F`` is the first-order low-pass ``z(t) = q z(t - 1) + (1 - q) v(t)`` from rest; run forwards and
then backwards it has zero phase (``Q`` symmetric, ``||Q||_2 < 1``), as
:func:`ilc_control.analysis.delay.filter_matrix` builds it for the certificates.
"""

from ._jit import kernel_jit

__all__: list[str] = []     # the kernels import these by name


@kernel_jit(nogil=True)
def _pd_update_block(yr, e_prev, K3, K4, elead):
    # the indirect law's PD set-point update (23) on e_k(t + elead), for a block (T, p, realisations); no
    # derivative at the last sample, where e_k(alpha + 1) does not exist (y_r(alpha) cannot reach the
    # outputs anyway)
    T, p, Mb = yr.shape
    for t in range(T):
        ta = min(t + elead, T - 1)
        tn = min(t + elead + 1, T - 1)
        for a in range(p):
            for b in range(p):
                c3 = K3[a, b]
                c4 = K4[a, b]
                for i in range(Mb):
                    yr[t, a, i] += c3 * e_prev[ta, b, i] + c4 * (e_prev[tn, b, i] - e_prev[ta, b, i])


@kernel_jit(nogil=True)
def _zero_phase_block(v, q):
    # v is (T, channels, realisations), each channel and realisation filtered alone
    T = v.shape[0]
    for a in range(v.shape[1]):
        for i in range(v.shape[2]):
            z = 0.0
            for t in range(T):
                z = q * z + (1.0 - q) * v[t, a, i]
                v[t, a, i] = z
            z = 0.0
            for t in range(T - 1, -1, -1):
                z = q * z + (1.0 - q) * v[t, a, i]
                v[t, a, i] = z


@kernel_jit(nogil=True)
def _zero_phase_serial(v, q):
    # one realisation: v is (T, channels)
    T = v.shape[0]
    for a in range(v.shape[1]):
        z = 0.0
        for t in range(T):
            z = q * z + (1.0 - q) * v[t, a]
            v[t, a] = z
        z = 0.0
        for t in range(T - 1, -1, -1):
            z = q * z + (1.0 - q) * v[t, a]
            v[t, a] = z


@kernel_jit(nogil=True)
def _direct_feedforward(Kd1, Kd2, Kd3, elead, u_prev, xp_prev, e_prev, ff):
    # the direct law's feed-forward before the filter: u_k-1 - Kd1 x_p,k-1 + Kd2 e(j + l)
    # + Kd3 (e(j + l + 1) - e(j + l)), both indices held at the last sample
    T, m = ff.shape
    n, p = xp_prev.shape[1], e_prev.shape[1]
    for j in range(T):
        ja = min(j + elead, T - 1)
        jn = min(j + elead + 1, T - 1)
        for a in range(m):
            s = u_prev[j, a]
            for b in range(n):
                s -= Kd1[a, b] * xp_prev[j, b]
            for b in range(p):
                s += Kd2[a, b] * e_prev[ja, b] + Kd3[a, b] * (e_prev[jn, b] - e_prev[ja, b])
            ff[j, a] = s


@kernel_jit(nogil=True)
def _direct_feedforward_block(Kd1, Kd2, Kd3, elead, u_prev, xp_prev, e_prev, ff):
    # _direct_feedforward for every realisation: arrays (T, channels, realisations)
    T, m, M = ff.shape
    n, p = xp_prev.shape[1], e_prev.shape[1]
    for j in range(T):
        ja = min(j + elead, T - 1)
        jn = min(j + elead + 1, T - 1)
        for a in range(m):
            for i in range(M):
                s = u_prev[j, a, i]
                for b in range(n):
                    s -= Kd1[a, b] * xp_prev[j, b, i]
                for b in range(p):
                    s += Kd2[a, b] * e_prev[ja, b, i] + Kd3[a, b] * (e_prev[jn, b, i] - e_prev[ja, b, i])
                ff[j, a, i] = s
