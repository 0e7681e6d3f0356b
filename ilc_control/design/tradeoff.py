"""The rate-radius trade-off: the fastest certified learning rate at each uncertainty radius."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._progress import long_running
from .._validation import choice, refuse_complex
from ..exceptions import NOT_CERTIFIED
from ..laws import MODELS, DirectLaw, IndirectLaw, InnerLaw, as_law
from ..laws.causal import learning_loop
from ..model import BatchProcess
from .common import check_process
from .optimal_gains import RATE_TOL, fastest_gains, with_learning_gains

__all__ = ["Tradeoff", "tradeoff"]


@dataclass(frozen=True)
class Tradeoff:
    """Certified rate against radius for one loop within a trial.

    ``rates[i]`` is the fastest trial-to-trial rate certified at ``radii[i]`` over the learning gains
    (NaN where no gains are certified there), ``laws[i]`` the law with those gains (None there).
    """

    radii: np.ndarray
    rates: np.ndarray
    laws: tuple

    def plot(self, ax: Any = None) -> Any:
        """Rate against radius; returns a :class:`control.ControlPlot` (as every plot of the toolbox)."""
        import matplotlib.pyplot as plt

        from ..plot import control_plot
        if ax is None:
            _, ax = plt.subplots(figsize=(5, 3.2), layout="constrained")
        ok = np.isfinite(self.rates)
        ax.plot(self.radii[ok], self.rates[ok], "o-", label="certified rate")
        if (~ok).any():
            ax.axvline(self.radii[~ok].min(), color="0.5", ls=":", label="no certified gains")
        ax.set_xlabel("uncertainty radius")
        ax.set_ylabel("rate  ||e_k+1|| / ||e_k||  (worst case)")
        ax.set_ylim(0, 1.02)
        ax.set_title("fastest certified learning rate")
        ax.legend(loc="lower right")
        return control_plot(ax)


@long_running("tradeoff")
def tradeoff(process: BatchProcess, law: Any, radii: Any, *, model: str = "causal") -> Tradeoff:
    """The fastest learning rate certified at each radius, for a fixed loop within a trial.

    Parameters
    ----------
    process : BatchProcess
    law : InnerLaw, IndirectLaw or DirectLaw, or a design result carrying one
        The loop within a trial (an indirect law's inner loop; a direct law's ``Ld, Kd1``); the
        learning gains are designed anew at each radius (``objective="rate"``).
    radii : sequence of float
        Non-negative radii.
    model : {"causal", "delay_free"}

    Returns
    -------
    Tradeoff

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding()
    >>> t = ilc.tradeoff(proc, ilc.cases.paper_gains(2, "indirect"), [0.0, 0.1])
    >>> bool(t.rates[0] <= t.rates[1] < 1)
    True
    """
    check_process(process)
    choice("model", model, MODELS)
    base = as_law(law, (InnerLaw, DirectLaw), "law").check(process)
    if isinstance(radii, (str, bytes)) or np.ndim(radii) != 1:
        raise TypeError(f"radii: expected a sequence of radii, got {radii!r}")
    refuse_complex("radii", radii)
    try:
        r = np.array(radii, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"radii: expected numbers, got {radii!r}") from exc
    if r.size == 0 or not np.all(np.isfinite(r)) or np.any(r < 0):
        raise ValueError(f"radii: expected one or more finite radii >= 0, got {radii!r}")
    if np.any(r > 0) and process.uncertainty is None:
        raise ValueError("radii: this process has no uncertainty description (D, Fa, Fb)")
    if isinstance(base, IndirectLaw):
        base = base.inner
    loop = learning_loop(base, process, model)
    rates: list[float] = []
    laws: list[Any] = []
    for radius in r:
        try:
            K, K4, lam, _ = fastest_gains(loop, float(radius), RATE_TOL)
        except NOT_CERTIFIED:
            rates.append(np.nan)
            laws.append(None)
            continue
        rates.append(lam)
        laws.append(with_learning_gains(base, K, K4, f"tradeoff, radius {radius:g}"))
    return Tradeoff(radii=r, rates=np.array(rates, dtype=float), laws=tuple(laws))
