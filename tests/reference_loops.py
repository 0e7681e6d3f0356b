"""Run one trial of the causal loop through python-control, for checking the kernel.

The loop is ``ilc_control.laws.closedloop.time_varying_loop``, a ``ct.nlsys`` written
with numpy and simulated by ``ct.input_output_response``: it shares no code with
the compiled kernel in ``ilc_control.sim.kernel`` (run by ``ilc_control.sim.engine``).
"""

import control as ct
import numpy as np

from ilc_control.laws.closedloop import time_varying_loop


def run_trial(process, L, Kp, kappa, w, d):
    """Simulate one trial from rest.

    ``w[:, j]`` is the feed-forward of the command issued at ``t = j - tau``
    (``j = 0..alpha``); ``d[:, t]`` the disturbance at plant time ``t``.
    Returns ``y(t)``, ``u(t - tau)`` for ``t = 0..alpha`` and the predictions
    ``x_p`` used by the commands ``j = 0..alpha``.
    """
    tau, T = process.tau, process.samples
    m = process.n_inputs
    s = np.arange(T + tau)
    W = np.zeros((m, T + tau))
    W[:, :T] = w
    D = np.zeros((process.n_disturbances, T + tau))
    D[:, tau:] = d
    out = ct.input_output_response(time_varying_loop(process, L, Kp, kappa), s,
                                   np.vstack([W, D])).outputs
    p = process.n_outputs
    return out[:p, tau:], out[p:p + m, tau:], out[p + m:, :T]
