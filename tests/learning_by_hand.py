"""The learning of a law over trials, written out for the tests: ``v_k+1 = Q (v_k + K e_k(t + l) + K4
(e_k(t + l + 1) - e_k(t + l)))`` on the loop's profile-to-output map ``G_d``, with ``Q`` scipy's
``lfilter`` run forwards and backwards and the lead by hand.

Nothing is shared with the kernels or :mod:`ilc_control.analysis.delay` but ``G_d``
(:func:`~ilc_control.analysis.delay.setpoint_map`, itself checked against the runtime on a plant with
its own register in test_delay.py). ``(K, K4)`` are the indirect law's ``(K3, K4)`` and the direct law's
``(Kd2, Kd3)``: the set-point, or the feed-forward (the command less ``Kd1 x_p``), learnt alike.
"""

import dataclasses

import numpy as np
from scipy.signal import lfilter

import ilc_control as ilc
from ilc_control.analysis.delay import setpoint_map


def by_hand(law, proc, d, trials, profiles=False, G=None):
    """The outputs (and profiles) of ``trials`` trials from rest on the nominal plant of delay d (one per
    trial if d is a sequence), or with the map ``G`` on every trial (``d`` then ignored)."""
    ds = np.broadcast_to(0 if G is not None else d, (trials,))
    Gs = {0: G} if G is not None else {x: setpoint_map(proc, law, int(x)) for x in set(ds.tolist())}
    r = np.asarray(proc.reference, dtype=float).ravel()
    T, q, lead = r.size, law.filter_pole, law.error_lead
    K, K4 = ((law.K3, law.K4) if isinstance(law, ilc.IndirectLaw) else (law.Kd2, law.Kd3))
    K, K4 = float(K[0, 0]), float(K4[0, 0])
    v, ys, vs = np.zeros(T), [], []
    for k in range(trials):
        y = Gs[int(ds[k])] @ v
        ys.append(y)
        vs.append(v)
        e = r - y
        a = np.minimum(np.arange(T) + lead, T - 1)
        v = v + K * e[a] + K4 * (e[np.minimum(a + 1, T - 1)] - e[a])
        if q:
            v = lfilter([1 - q], [1, -q], v)
            v = lfilter([1 - q], [1, -q], v[::-1])[::-1]
    return (np.array(ys), np.array(vs)) if profiles else np.array(ys)


def rms57(proc, ys):
    """(57): the RMS over t = 1..alpha of each trial's error."""
    e = np.asarray(proc.reference, dtype=float).ravel() - ys
    return np.sqrt(np.mean(e[:, 1:] ** 2, axis=1))


def range_designs(proc, gains):
    """``design_over_delays`` from ``gains`` over 3..6, for a delay constant and one changing between trials:
    ``{varies: (process, design)}`` (the range tests' fixture, indirect and direct alike)."""
    out = {}
    for varies in ("constant", "trial"):
        wide = dataclasses.replace(proc, tau_range=(3, 6), delay_varies=varies)
        out[varies] = (wide, ilc.design_over_delays(wide, gains))
    return out

