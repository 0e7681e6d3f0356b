"""Every gain of a learning law at once, for the largest certified radius or the fastest rate: convex steps.

The certificate of a law on the loop that runs (:func:`~ilc_control.certify`) has two Lyapunov
matrices: ``P`` for robust stability within a trial, ``S = diag(S_state, S_pass)`` for stability
along the trial. It is bilinear in them and the gains together. On the loop at plant time, before
its unobservable part is removed, every matrix the certificate reads (``A``, ``F`` of the loop
within a trial; ``Xi0``, ``E``, ``H`` of its repetitive process) is affine in all the gains jointly
for the direct law (``[Ld, Kd1, Kd2, Kd3]``): the observer, the feedback and the learning gains never
multiply one another there. In the indirect law the learning gains reach the plant through the
set-point gain ``K1`` (a product), so its two groups, ``[L, K1, K2]`` and ``[K3, K4]``, are stepped in
turn, each affine with the other fixed. Affinity is checked on every call, at a random point. So:

* with the gains fixed, ``P`` and ``S`` are the certificate's own LMIs (a Lyapunov step);
* with ``P``, ``S`` fixed, the certificate is an LMI in the gains and the S-procedure's multipliers
  (a gains step):
  ``[[-P, A(g)'P, F(g)'], [P A(g), -P + e1 r^2 P D0 D0' P, 0], [F(g), 0, -e1 I]] < 0`` and the same
  with ``S``, ``Xi0(g)``, ``E``, ``H(g)``.

One iteration for the radius: the Lyapunov step at the law's certified radius (just inside), the gains step
at that radius with the margin maximised, then a line search along the gains' change, doubling the step
while the certified radius does not fall (:func:`~ilc_control.certified_radius`, judged apart from the
steps). For the rate at a given radius: the Lyapunov step at the certified rate (just above), the gains step
minimising ``t = rate^2`` on the pass block, the line search on :func:`~ilc_control.certified_rate`. A new
law is kept only if it is certified further (faster): the objective is monotone and every iterate is
certified. The line search is what makes the method useful: the gains step alone moves the radius very
little per iteration (the known slowness of alternating Lyapunov-gain iterations), but its direction is
good. What it reaches on the case study is measured in ``benchmarks/RESULTS.md`` (section "Joint design").
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._progress import long_running
from .._validation import as_int, as_positive_float, as_tolerance
from ..analysis import certified_radius, certified_rate, certify
from ..analysis.causal_lmis import robust_lyapunov_moved, trial_lmi_moved, trial_lmi_solution
from ..exceptions import (NOT_CERTIFIED, DesignError, InaccurateSolutionWarning, InfeasibleDesignError,
                          NumericalFailureError, Status)
from ..laws import DirectLaw, IndirectLaw, as_law
from ..laws.causal import learning_loop
from ..laws.repetitive import trial_process
from ..lmi import LMIProgram
from ..model import BatchProcess
from .common import at_nominal_delay, check_process, covers_the_range, ilc_design
from .joint_affine import Affine
from .objectives import JOINT, check_objective_name
from .result import Design

__all__ = ["JointDesign", "joint_design", "MAX_STEP"]

#: the line search doubles the gains' change up to this factor
MAX_STEP = 2 ** 16
#: the Lyapunov step is taken this far inside the certified radius (relative), where it has a margin;
#: when the first stalls, the second (a Lyapunov matrix with more room, another direction)
INSIDE = (1e-3, 1e-2)


@dataclass(frozen=True)
class JointDesign:
    """The law found, and what each iteration did.

    ``history[0]`` is the starting law; then one row per iteration: ``iteration``, ``radius`` or
    ``rate`` (the objective's certified value after it), ``steps`` (per group of gains stepped, the
    line search's factor on the gains step's change; 0 for a group that did not improve),
    ``improved`` and ``reason`` (None, or why a group did not improve). ``design`` is the
    :class:`Design` found, ``law`` its law (as every design result exposes them).
    """

    design: Design
    start_value: float
    objective: str
    history: tuple

    @property
    def law(self) -> Any:
        """The law found (``design.law``)."""
        return self.design.law

    @property
    def iterations(self) -> int:
        """Iterations run (the starting law not counted)."""
        return len(self.history) - 1

    @property
    def value(self) -> float:
        """The certified radius, or rate, of the law found."""
        return float(self.history[-1][self.objective])     # a row that did not improve repeats the best

    def __repr__(self) -> str:
        return (f"JointDesign(certified {self.objective} {self.start_value:.4g} -> {self.value:.4g} in"
                f" {self.iterations} iterations)")


def _lyapunov(aff: Affine, r: float, solver: str, rate: float = 1.0) -> tuple[np.ndarray, np.ndarray, Affine]:
    """``P`` and ``S`` of the certificate for ``aff``'s own gains at radius ``r`` and ``rate`` (margins
    maximised), and ``aff`` in the coordinates they were solved in (a breakdown is retried in others; the
    gains step is posed there too: measured with a stand-in breakdown, ``P`` and ``S`` mapped back to the
    coordinates posed left that step a margin of 4.3e-11, under the solver's floor)."""
    P, M = robust_lyapunov_moved(aff.law.uncertain_loop(aff.process, "causal", "natural"), r, solver=solver)
    X = aff.M0
    sol, N = trial_lmi_moved(X["Xi0"], X["E"], X["H"], aff.ns, r, rate=rate, solver=solver)
    Nx, ns = X["Xi0"].shape[0], aff.ns
    S = np.block([[sol.values["S1"], np.zeros((ns, Nx - ns))], [np.zeros((Nx - ns, ns)), sol.values["S2"]]])
    if rate == 1.0:
        return P, S, aff.moved(M, N)
    # the rate's gains step is a minimisation, with every LMI asked to hold by an absolute 1e-7; both
    # LMIs are homogeneous in their Lyapunov matrix and multiplier, and scaled to a smallest eigenvalue of
    # 1 their margins are not lost under it (as solved, S <= I, the step was infeasible at the current
    # gains). The radius's step maximises the margin instead, and keeps the matrices as solved: scaled,
    # its margin fell under the solver's floor (1e-9) one iteration in
    return P / np.linalg.eigvalsh(P)[0], S / np.linalg.eigvalsh(S)[0], aff.moved(M, N)


def _gains_step(aff: Affine, P: np.ndarray, S: np.ndarray, r: float, solver: str,
                fastest: bool = False) -> np.ndarray:
    """The gains certified with ``P``, ``S`` fixed at radius ``r``, the margin maximised (``aff``'s own
    gains are one); ``fastest``: the pass block asked to shrink by ``t = rate^2``, ``t`` minimised."""
    ng, ns = aff.g0.size, aff.ns
    prog = LMIProgram(f"all gains with the Lyapunov matrices fixed, radius {r:g}")
    prog.matrix("dg", ng, 1)
    prog.scalar("e1")
    prog.scalar("e2")
    if fastest:
        prog.scalar("t")
    r2 = float(r) ** 2

    def target(v, o):       # diag(S_state, t S_pass): what S must exceed after one trial
        if not fastest:
            return o.c(S)
        Z = o.zeros(ns, S.shape[0] - ns)
        return o.block([[o.c(S[:ns, :ns]), Z], [Z.T, v.t * o.c(S[ns:, ns:])]])

    def aff_expr(v, o, key):
        expr = o.c(aff.M0[key])
        for i in range(ng):
            expr = expr + v.dg[i, 0] * o.c(aff.basis[i][key])
        return expr

    def petersen(L, X, H, U, e, o, top=None):
        LX = o.mm(o.c(L), X)
        return o.sym([[-(o.c(L) if top is None else top), LX.T, H.T],
                      [-o.c(L) + e * r2 * o.c(L @ U @ U.T @ L), None], [-e * o.eye(H.shape[0])]], name="Petersen")

    prog.lmi("within the trial, P fixed",
             lambda v, o: petersen(P, aff_expr(v, o, "A"), aff_expr(v, o, "F"), aff.M0["D0"], v.e1, o))
    prog.lmi("along the trial, S fixed",
             lambda v, o: petersen(S, aff_expr(v, o, "Xi0"), aff_expr(v, o, "H"), aff.M0["E"], v.e2, o,
                                   target(v, o)))
    prog.positive("e1 > 0", lambda v, o: v.e1 * o.eye(1))
    prog.positive("e2 > 0", lambda v, o: v.e2 * o.eye(1))
    if fastest:
        prog.positive("t > 0", lambda v, o: v.t * o.eye(1))
        prog.bound("t <= 1", lambda v, o: v.t * o.eye(1), 1.0)
    with warnings.catch_warnings():
        # the step only proposes a direction: nothing is claimed of its t, and every law it leads to is
        # judged by the certificate's own bisection; an optimum approached, not attained, is no news here
        warnings.simplefilter("ignore", InaccurateSolutionWarning)
        sol = prog.solve(solver=solver, minimise=(lambda v, o: v.t) if fastest else None)
    return aff.g0 + sol.values["dg"].ravel()


@dataclass(frozen=True)
class _Goal:
    """What the iterations improve: the certified radius, or the certified rate at ``radius``."""

    objective: str
    radius: float
    tol: float

    def value(self, process: BatchProcess, law: Any) -> float:
        """The certified radius, or rate; the worst value for a law the process refuses, or a solver failure."""
        worst = 0.0 if self.objective == "radius" else float("inf")
        try:
            law = law.check(process)
        except ValueError:          # the step proposed gains this process cannot run (a typed refusal)
            return worst
        try:
            if self.objective == "radius":
                return certified_radius(process, law, tol=self.tol)
            # finer than the improvement asked for, so that one is not lost between grid points
            rate = certified_rate(process, law, radius=self.radius, tol=self.tol / 4).rate
            return float("inf") if rate is None else rate
        except NumericalFailureError:   # nothing is known of this law: not an improvement
            return worst

    def better(self, new: float, old: float) -> bool:
        """``new`` beats ``old`` by more than ``tol`` (relative for a radius, absolute for a rate)."""
        return new > old * (1 + self.tol) if self.objective == "radius" else new < old - self.tol

    def step(self, aff: Affine, value: float, inside: float, solver: str) -> np.ndarray:
        """The Lyapunov step a little inside ``value``, then the gains step: the gains proposed."""
        if self.objective == "radius":
            P, S, there = _lyapunov(aff, value * (1 - inside), solver)
            return _gains_step(there, P, S, value * (1 - inside), solver)
        P, S, there = _lyapunov(aff, self.radius, solver, rate=min(1.0, value * (1 + inside)))
        return _gains_step(there, P, S, self.radius, solver, fastest=True)


def _groups(process: BatchProcess, law: Any) -> list[tuple[str, ...]]:
    """The gains stepped together: all of them where the certificate is affine in them jointly (the direct
    law), else the loop's within a trial, then the learning gains (the indirect law, whose learning gains
    reach the plant through ``K1``)."""
    try:
        Affine(process, law, law.GAINS)
        return [law.GAINS]
    except DesignError:
        return [law.inner.GAINS, ("K3", "K4")]


def _iterate(process: BatchProcess, aff: Affine, value: float, goal: _Goal, solver: str) -> tuple | str:
    """One iteration on ``aff``'s gains: ``(law, its value, step)`` if it beats ``value`` by more than the
    goal's ``tol``, else why not."""
    reason = ""
    g = aff.g0
    for inside in INSIDE:       # a stall just inside the certified value is retried from deeper inside
        try:
            change = goal.step(aff, value, inside, solver) - g
        except (*NOT_CERTIFIED, NumericalFailureError) as exc:
            reason = f"a step has no solution: {exc}"
            continue
        best, step = _line_search(process, aff, g, change, goal)
        if goal.better(best, value):
            return aff.law_at(g + step * change), best, step
        reason = f"the {goal.objective} improved by less than tol = {goal.tol:g}"
    return reason


def _line_search(process: BatchProcess, aff: Affine, g: np.ndarray, change: np.ndarray,
                 goal: _Goal) -> tuple[float, float]:
    """The goal's value along ``g + step * change``, the step doubled from 1 while it does not get worse."""
    sign = 1.0 if goal.objective == "radius" else -1.0
    best, best_step, step = goal.value(process, aff.law_at(g + change)), 1.0, 2.0
    while step <= MAX_STEP:
        trial = goal.value(process, aff.law_at(g + step * change))
        if sign * trial < sign * best:      # a tie goes on: the values are bisections' grid points
            break
        best, best_step, step = trial, step, 2 * step
    return best, best_step


@long_running("joint_design")
def joint_design(process: BatchProcess, start: Any = None, *, objective: str = "radius", radius: float | None = None,
                 iterations: int = 25, tol: float = 1e-3, solver: str = "cvxopt") -> JointDesign:
    """All the gains of a learning law (within the trial and the learning gains) improved together on the
    loop that runs, by alternating convex steps, for the largest certified radius or the fastest
    certified rate.

    Parameters
    ----------
    process : BatchProcess
        With an uncertainty description.
    start : DirectLaw or IndirectLaw, or a design result carrying one, optional
        The law to start from; it must be certified (at some radius; for ``"rate"``, at ``radius``).
        Default: the direct law designed for the objective (``design_direct_ilc(process,
        disturbance="repetitive", objective=...)``), whose loop within a trial comes from the
        delay-free joint LMI (68).
    objective : {"radius", "rate"}
        ``"radius"``: the largest radius the whole law is certified for (:func:`~ilc_control.certified_radius`).
        ``"rate"``: the fastest trial-to-trial rate certified over ``||Delta|| <= radius``
        (:func:`~ilc_control.certified_rate`).
    radius : float, optional
        For ``"rate"``: the radius (default a design's own, else the process's).
    iterations : int
        At most this many iterations; the search stops earlier when one improves by less than ``tol``.
    tol : float
        Accuracy of the values compared, in ``[1e-12, 1)``: relative for a radius, absolute for a rate.

    Returns
    -------
    JointDesign
        ``law`` is the :class:`Design` of the best law, certified (by :func:`~ilc_control.certify`) at
        ``law.radius``; for ``"rate"``, ``law.measures["rate"]`` is its certified rate. ``history``
        says what each iteration did.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> jd = ilc.joint_design(proc, iterations=2)
    >>> jd.design.radius > jd.start_value and jd.iterations == 2
    True
    """
    wide, process = check_process(process), at_nominal_delay(process)     # a range: certified at the end
    check_objective_name(objective, JOINT, "joint_design")
    if process.uncertainty is None:
        raise ValueError("process: joint_design improves a law over its uncertainty; this process has no uncertainty"
                         " description (D, Fa, Fb)")
    iterations = as_int("iterations", iterations, minimum=1)
    tol = as_tolerance("tol", tol)
    if objective == "radius" and radius is not None:
        raise ValueError(f"radius: objective='radius' finds the radius; got radius={radius!r} as well: drop it, or"
                         " use objective='rate' at that radius")
    if radius is None:
        radius = getattr(start, "radius", None) if getattr(start, "law", None) is not None else None
    r = process.radius if radius is None else as_positive_float("radius", radius, allow_zero=True)
    if start is None:
        from .direct import design_direct_ilc
        start = design_direct_ilc(process, disturbance="repetitive", objective=objective, solver=solver,
                                  **({"radius": r} if objective == "rate" else {}))
    law = as_law(start, (IndirectLaw, DirectLaw), "start").check(process)
    goal = _Goal(objective, r, tol)
    value = goal.value(process, law)
    if not np.isfinite(value) or value <= 0:
        where = "at any radius" if objective == "radius" else f"at radius {r:g}"
        raise InfeasibleDesignError(f"start: the law is not certified {where} on the loop that runs; joint_design"
                                    " improves a certified law", status=Status.INFEASIBLE)
    groups = _groups(process, law)
    history: list[dict] = [{"iteration": 0, objective: value, "steps": (), "improved": False, "reason": "start"}]
    for it in range(1, iterations + 1):
        row: dict = {"iteration": it, objective: value, "steps": (), "improved": False, "reason": None}
        for names in groups:
            found = _iterate(process, Affine(process, law, names), value, goal, solver)
            if isinstance(found, str):
                row["reason"], row["steps"] = found, row["steps"] + (0.0,)
                continue
            law, value, step = found
            row.update({objective: value, "steps": row["steps"] + (step,), "improved": True, "reason": None})
        history.append(row)
        if not row["improved"]:
            break
    design = _final(process, law, goal, value, len(history) - 1, solver)
    covers_the_range("joint_design", wide, design.law, design.radius)     # refused, naming delays not covered
    return JointDesign(design=design, start_value=history[0][objective], objective=objective, history=tuple(history))


def _final(process: BatchProcess, law: Any, goal: _Goal, value: float, iterations: int, solver: str) -> Design:
    """The :class:`Design` of the law found: its certificate solved again, and checked by ``certify``."""
    kind = "Ld, Kd1, Kd2, Kd3" if isinstance(law, DirectLaw) else "L, K1, K2, K3, K4"
    what = "the largest certified radius" if goal.objective == "radius" else "the fastest certified rate"
    r = value if goal.objective == "radius" else goal.radius
    rate = 1.0 if goal.objective == "radius" else value
    law = dataclasses.replace(law, source=f"designed: {kind} jointly for {what} on the loop that runs"
                                          f" ({iterations} alternating convex iterations), radius {r:.6g}")
    trial = trial_process(learning_loop(law, process, "causal"), *law.learning_gains)
    try:
        sol = trial_lmi_solution(*trial, r, rate=rate, solver=solver)
    except NOT_CERTIFIED:   # certified at the value itself; its margin may be thinner than this solve's
        if goal.objective == "radius":
            r *= 1 - INSIDE[0]
        else:
            rate = min(1.0, rate + goal.tol)
        sol = trial_lmi_solution(*trial, r, rate=rate, solver=solver)
    cert = certify(process, law, radius=r, search=False, level=False)
    checks = {"certified at the radius (certify's LMIs)": cert.certified}
    measures = {"iterations": float(iterations)}
    if goal.objective == "rate":
        measures["rate"] = rate
    return ilc_design(process, law, sol, lmi=f"all gains jointly ({goal.objective}), alternating convex steps,"
                      " causal loop", radius=r, disturbance="repetitive", checks=checks,
                      measures=measures, model="causal")
