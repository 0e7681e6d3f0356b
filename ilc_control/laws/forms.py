"""Function forms of the laws' methods, accepting a law or a design result that carries one."""

from typing import Any

import control as ct
import numpy as np

from .base import as_law
from .causal import controller_delay
from .labels import learnt_label
from .direct import DirectLaw
from .indirect import IndirectLaw, InnerLaw
from .repetitive import RepetitiveProcess

__all__ = ["repetitive_form", "lifted_map", "inner_closed_loop", "controller_statespace"]


def repetitive_form(process: Any, gains: Any, kappa: float = 0.0, model: str = "delay_free") -> RepetitiveProcess:
    """The repetitive process (28) (indirect law) or (63) (direct law) at a frozen ``Delta = kappa I``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding()
    >>> rp = ilc.repetitive_form(proc, ilc.cases.paper_gains(1, "indirect"))
    >>> rp.Xi.shape
    (6, 6)
    """
    law = as_law(gains, (IndirectLaw, DirectLaw))
    return law.repetitive_form(process, kappa, model=model)


def lifted_map(process: Any, gains: Any, kappa: float = 0.0) -> np.ndarray:
    """The trial-to-trial error map over one finite trial as a matrix: ``e_k+1 = G_T e_k``.

    ``G_T`` is the lower-triangular Toeplitz matrix of the Markov parameters of ``G(z)``
    (``D`` on the diagonal), exact for a Delta repeated on every trial and no disturbance
    change; samples ``t = 0..alpha``.
    """
    return as_law(gains, (IndirectLaw, DirectLaw)).lifted_map(process, kappa)


def inner_closed_loop(process: Any, gains: Any, *, model: str = "causal") -> ct.StateSpace:
    """The nominal inner loop (observer, predictor, K1/K2 law) as a ``control.StateSpace``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> cl = ilc.inner_closed_loop(proc, ilc.cases.paper_gains(1, "indirect"))
    >>> cl.nstates, cl.ninputs, cl.noutputs
    (8, 2, 2)
    """
    return as_law(gains, InnerLaw).closed_loop(process, model=model)


def controller_statespace(process: Any, gains: Any) -> ct.StateSpace:
    """A learning law within a trial as a discrete ``control.StateSpace``: inputs ``[y; w]``, output ``u``
    (the command issued at ``t``), for deployment outside the toolbox. Labelled as every loop of the
    toolbox (:mod:`ilc_control.laws.labels`): ``y[i]``, then ``w`` as ``y_r(t+tau)[i]`` (indirect) or
    ``u_ff(t+tau)[i]`` (direct), and ``u[i]``, the plant's own input label, so that ``ct.interconnect``
    with ``process.delayed_plant`` closes the loop by name.

    ``w`` is what the learning law updates: the set-point ``y_r(t + tau)`` of the indirect law (read
    ``tau`` samples ahead, as the command acts then), the feed-forward input ``u_k(t + tau)`` of the
    direct law, whose learning adds its feedback terms on top (its trial 0 is the open loop ``u_0 = 0``
    unless it runs its feedback from trial 0). The states are the observer's and, with the predictor
    structure, the last ``tau`` commands.
    """
    law = as_law(gains, (IndirectLaw, DirectLaw))
    c = law.controller(process)
    p, m = process.n_outputs, process.n_inputs
    By_y, By_r, Dy_y, Dy_r = c.By[:, :p], c.By[:, p:], c.Dy[:, :p], c.Dy[:, p:]
    states = [f"xh[{i}]" for i in range(c.Ac.shape[0])]
    if not (By_r.size and (np.any(By_r) or np.any(Dy_r))):
        A, B = c.Ac, np.hstack([By_y, c.Bw])
        Cm, D = c.Cc, np.hstack([Dy_y, c.Dw])
    else:
        nr = By_r.shape[1]
        S = np.eye(nr, k=m)                 # r = [u(t - tau); ..; u(t - 1)], shifted by one command
        E = np.zeros((nr, m))
        E[nr - m:] = np.eye(m)
        A = np.block([[c.Ac, By_r], [E @ c.Cc, S + E @ Dy_r]])
        B = np.block([[By_y, c.Bw], [E @ Dy_y, E @ c.Dw]])
        Cm, D = np.hstack([c.Cc, Dy_r]), np.hstack([Dy_y, c.Dw])
        states += [f"u(t-{process.tau - j // m})[{j % m}]" for j in range(nr)]

    def names(base: str, k: int) -> list[str]:
        return [f"{base}[{i}]" for i in range(k)]       # python-control's own labelling, one channel too

    kind = "indirect" if isinstance(law, IndirectLaw) else "direct"
    learnt = learnt_label("y_r" if kind == "indirect" else "u_ff", controller_delay(process, c))
    return ct.ss(A, B, Cm, D, process.plant.dt, inputs=names("y", p) + names(learnt, c.Bw.shape[1]),
                 outputs=names("u", m), states=states, name=f"{kind} ILC controller")
