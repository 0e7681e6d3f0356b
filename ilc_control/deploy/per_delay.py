"""The set-point learnt per delay, for a plant whose delay changes from trial to trial within the range.

A learning law on such a plant learns towards the delays of the last few trials, and a trial whose delay
is far from the ones before misses: the range law of :func:`~ilc_control.design_over_delays` ends above
5 % of trial 0's error on 13 to 20 of 50 random delay sequences, though one set-point (the band of
``RangeDesign.floor``) leaves under 5 % at every delay. Learning per delay reaches it:

* after each trial the delay it ran with is the one whose model plant, with the stated uncertainty's
  coefficients fitted, explains the trial's commands and outputs best, by a likelihood-ratio test at level
  0.01 (:class:`~ilc_control.deploy.naming.DelayNamer`). Two weaker tests came first. The model-free ARX
  estimate the adaptive experiment uses (:func:`~ilc_control.estimate_delay`): on the case study with
  white output noise of 1 % of the reference's peak it pinned one delay in 11 of 150 trials, and its most
  likely delay was right in 39. The error each delay's loop predicts from its learnt target: right on
  the model, but on plants with a constant ``||Delta|| = 0.015`` it named 106 of 600 trials wrong;
* that trial's error with what its set-point did removed on the model, ``e + G_d v`` (``G_d`` the law's
  map from the set-point to the output at delay ``d``, :func:`~ilc_control.laws.phases.setpoint_map`),
  is a measurement of what delay ``d`` asks for (the reference less a repetitive disturbance); its mean
  over the trials that delay ran is kept;
* the next set-point is the least-squares fit of every delay's target seen, each delay counted once,
  however often it ran (fitting the trials as they came weights a delay drawn rarely less: 41-47 of 50).

A trial that names no delay keeps the fit of the targets (before any delay is named, trial 0, the law's
own update: it is what excites the plant). With the model exact the set-point is a fixed function of the
targets; a model error feeds back through the fit, and :func:`~ilc_control.certify_per_delay` bounds that
loop (:meth:`PerDelay.certificate`): the targets converge for every uncertainty in the radius it
certifies, as long as each trial's delay is named right or not at all. What it reaches on the case study
is measured by ``benchmarks/bench_delay.py`` (``benchmarks/RESULTS.md``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .naming import DelayNamer
from .runtime import Runtime

__all__ = ["PerDelay", "per_delay_learning"]


class PerDelay:
    """The per-delay learning of one experiment: its targets, and the set-point they give."""

    def __init__(self, process: Any, runtime: Runtime) -> None:
        from ..analysis.certificates import certify
        from ..laws import IndirectLaw

        if not isinstance(runtime.law, IndirectLaw):
            raise TypeError("learn_per_delay: expected an indirect law (its set-point is what is learnt per delay;"
                            f" a direct law's feed-forward is rebuilt from each trial), got a"
                            f" {type(runtime.law).__name__}")
        if len(process.delays) < 2:
            raise ValueError(f"learn_per_delay: the process states one delay ({process.tau}): give it"
                             " tau_range=(lo, hi)")
        cert = certify(process, runtime.law, radius=0.0, part="inner", search=False, level=False)
        if not cert.certified:
            bad = sorted(d for d, v in cert.delays.items() if not v.certified)
            raise ValueError(f"learn_per_delay: the law's loop within the trial must be certified over the process's"
                             f" delays {process.delays[0]}..{process.delays[-1]}; it is not at {bad}."
                             " ilc.design_over_delays(process) designs one")
        self.process = process
        self._law = runtime.law
        #: the delay named after each trial (None where none was)
        self.named: list[int | None] = []
        self.targets: dict[int, np.ndarray] = {}
        self.counts: dict[int, int] = {}
        #: names each trial's delay from what it issued and measured
        self.namer = DelayNamer(process)
        self._maps: dict[int, np.ndarray] = {}

    def _map(self, law: Any, d: int) -> np.ndarray:
        from ..analysis.delay import setpoint_map

        if d not in self._maps:
            self._maps[d] = setpoint_map(self.process, law, d)
        return self._maps[d]

    def after_trial(self, rt: Runtime, setpoint: Any, issued: np.ndarray,
                    seen: np.ndarray) -> tuple[Runtime, dict[str, Any]]:
        """``(the runtime of the next trial, the record)`` after a trial that ran the set-point ``setpoint``
        ``(p, T)``, issued the commands ``issued`` and measured ``seen`` (:meth:`DelayNamer.name`)."""
        v = np.asarray(setpoint, dtype=float).T.reshape(-1)
        e = rt.errors.T.reshape(-1)
        d, why = self.namer.name(issued, seen)
        self.named.append(d)
        if d is None:
            if not self.targets:            # nothing learnt yet: the law's own update excites the plant
                return rt, {**why, **self._saved()}
            # the fit of the targets stays: the certificate (analysis.per_delay) covers only a set-point
            # that is the fit of the targets
            return self._fitted(rt, why)
        self.namer.learn(d)
        target = e + self._map(rt.law, d) @ v
        n = self.counts.get(d, 0)
        self.targets[d] = target if n == 0 else self.targets[d] + (target - self.targets[d]) / (n + 1)
        self.counts[d] = n + 1
        return self._fitted(rt, {"delay": d, **why})

    def _fitted(self, rt: Runtime, why: dict[str, Any]) -> tuple[Runtime, dict[str, Any]]:
        """The runtime of the next trial with the least-squares fit of the targets as its set-point."""
        p, T = self.process.n_outputs, self.process.samples
        seen = sorted(self.targets)
        # t = 0 is not reached by any set-point (the output at rest): the fit is over t = 1..alpha
        A = np.vstack([self._map(rt.law, x)[p:] for x in seen])
        v = np.linalg.lstsq(A, np.concatenate([self.targets[x][p:] for x in seen]), rcond=None)[0]
        if not np.all(np.isfinite(v)):      # fail safe: never a non-finite set-point
            return rt, {**why, "reason": "the fit is not finite; the law's own update stands", **self._saved()}
        state = rt.state()
        state["setpoint"] = v.reshape(T, p).tolist()
        return Runtime.from_state(state, self.process), {**why, **self._saved()}

    def certificate(self, radius: float | None = None) -> Any:
        """The certificate along the trial of this learning (:func:`~ilc_control.certify_per_delay`) at
        ``radius`` (default the process's), for the process's ``delay_varies``: state ``"trial"`` for a delay
        that changes between trials ("constant" judges each delay alone)."""
        from ..analysis.per_delay import certify_per_delay

        return certify_per_delay(self.process, self._law, radius)

    def _saved(self) -> dict[str, Any]:
        return {"targets": {str(d): t.tolist() for d, t in self.targets.items()},
                "counts": {str(d): n for d, n in self.counts.items()},
                "namer": self.namer.state()}

    def restore(self, records: list[dict[str, Any]]) -> None:
        """The targets after the last stored trial (its record's ``per_delay``)."""
        last = next((r["per_delay"] for r in reversed(records) if "per_delay" in r), None)
        self.named = [r["per_delay"].get("delay") if "per_delay" in r else None for r in records]
        self.targets, self.counts = {}, {}
        self.namer = DelayNamer(self.process)
        if last is not None:
            self.targets = {int(d): np.asarray(t, dtype=float) for d, t in last["targets"].items()}
            self.counts = {int(d): int(n) for d, n in last["counts"].items()}
            # a store written before the fit was kept has none: the fits start from zero again
            self.namer.restore(last.get("namer", {"fitted": None}))


def per_delay_learning(process: Any, runtime: Runtime, learn: Any, adapt: bool) -> PerDelay | None:
    """The experiment's ``learn_per_delay`` checked: its learning, or None when not asked."""
    if not isinstance(learn, bool):
        raise TypeError(f"learn_per_delay: expected True or False, got {learn!r}")
    if learn and adapt:
        raise ValueError("learn_per_delay: not with adapt_delay (one switches the law for one delay, the other"
                         " learns for every delay of the range); choose one")
    return PerDelay(process, runtime) if learn else None
