"""The learning filter inside the kernels: ``Q = F^T F`` over the trial, in place.

``F`` is the first-order low-pass ``z(t) = q z(t - 1) + (1 - q) v(t)`` from rest; run forwards and
then backwards it has zero phase (``Q`` symmetric, ``||Q||_2 < 1``), as
:func:`ilc_control.analysis.delay.filter_matrix` builds it for the certificates.
"""

from ._jit import kernel_jit

__all__: list[str] = []     # the kernels import these by name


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
