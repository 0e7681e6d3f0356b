"""Every gain of a learning law at once, for the largest certified radius: alternating convex steps.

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

One iteration: the Lyapunov step at the law's certified radius (just inside), the gains step at that
radius with the margin maximised, then a line search along the gains' change, doubling the step while
the certified radius grows (:func:`~ilc_control.certified_radius`, judged apart from the steps). The
new law is kept only if its certified radius is larger: the radius is monotone and every iterate is
certified. The line search is what makes the method useful: the gains step alone moves the radius by
about 1e-4 relative per iteration (the injection-molding direct law at tau = 4: 0.73738, 0.73747,
0.73755, ...), the known slowness of alternating Lyapunov-gain iterations, but its direction is good.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_int, as_tolerance
from ..analysis import certified_radius, certify
from ..analysis.causal_lmis import robust_stability_lmi, trial_lmi
from ..exceptions import DesignError, InfeasibleDesignError, NumericalFailureError
from ..laws import DirectLaw, IndirectLaw, as_law
from ..laws.causal import learning_loop
from ..laws.repetitive import trial_process
from ..lmi import LMIProgram
from ..model import BatchProcess
from .common import check_process, ilc_design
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

    ``history[0]`` is the starting law; then one row per iteration: ``iteration``, ``radius`` (the
    certified radius after it), ``steps`` (per group of gains stepped, the line search's factor on
    the gains step's change; 0 for a group that did not improve), ``improved`` and ``reason`` (None,
    or why a group did not improve).
    """

    law: Design
    start_radius: float
    history: tuple

    @property
    def iterations(self) -> int:
        """Iterations run (the starting law not counted)."""
        return len(self.history) - 1

    def __repr__(self) -> str:
        return (f"JointDesign(certified radius {self.start_radius:.4g} -> {self.law.radius:.4g} in"
                f" {self.iterations} iterations)")


class _Affine:
    """The certificate's matrices as affine functions of the flattened gains."""

    KEYS = ("A", "D0", "F", "Xi0", "E", "H")

    def __init__(self, process: BatchProcess, law: Any, names: tuple[str, ...]) -> None:
        self.process, self.law = process, law
        self.names = names
        self.shapes = [np.shape(getattr(law, k)) for k in self.names]
        self.g0 = np.concatenate([np.ravel(getattr(law, k)) for k in self.names]).astype(float)
        self.M0, self.ns = self.matrices(self.g0)
        self.basis = []
        for i in range(self.g0.size):
            Mi, _ = self.matrices(self.g0 + np.eye(self.g0.size)[i])
            self.basis.append({k: Mi[k] - self.M0[k] for k in self.KEYS})
        self._verify()

    def law_at(self, g: np.ndarray, source: str = "") -> Any:
        parts, i = {}, 0
        for name, shape in zip(self.names, self.shapes):
            k = int(np.prod(shape))
            parts[name] = g[i:i + k].reshape(shape)
            i += k
        return dataclasses.replace(self.law, **parts, source=source or self.law.source)

    def matrices(self, g: np.ndarray) -> tuple[dict[str, np.ndarray], int]:
        law = self.law_at(g)
        within = law.uncertain_loop(self.process, "causal", "natural")
        Xi0, E, H, ns = trial_process(law.uncertain_loop(self.process, "causal", "plant"), *law.learning_gains)
        return {"A": within.A, "D0": within.D0, "F": within.F, "Xi0": Xi0, "E": E, "H": H}, ns

    def at(self, dg: np.ndarray) -> dict[str, np.ndarray]:
        return {k: self.M0[k] + sum(d * B[k] for d, B in zip(dg, self.basis)) for k in self.KEYS}

    def _verify(self) -> None:
        """The gains step rests on affinity: checked at a random point, to round-off."""
        dg = np.random.default_rng(0).normal(size=self.g0.size)
        exact, _ = self.matrices(self.g0 + dg)
        predicted = self.at(dg)
        for k in self.KEYS:
            scale = 1.0 + float(np.max(np.abs(exact[k])))
            if np.max(np.abs(exact[k] - predicted[k])) > 1e-9 * scale:
                raise DesignError(f"joint_design: the certificate's {k} is not affine in the gains"
                                  f" {', '.join(self.names)} of this law", status="not affine")


def _lyapunov(aff: _Affine, g: np.ndarray, r: float, solver: str) -> tuple[np.ndarray, np.ndarray]:
    """``P`` and ``S`` of the certificate for the gains ``g`` at radius ``r`` (margins maximised)."""
    law = aff.law_at(g)
    P = robust_stability_lmi(law.uncertain_loop(aff.process, "causal", "natural"), r).solve(solver=solver).values["P"]
    M = aff.at(g - aff.g0)
    sol = trial_lmi(M["Xi0"], M["E"], M["H"], aff.ns, r).solve(solver=solver).values
    Nx, ns = M["Xi0"].shape[0], aff.ns
    S = np.block([[sol["S1"], np.zeros((ns, Nx - ns))], [np.zeros((Nx - ns, ns)), sol["S2"]]])
    return P, S


def _gains_step(aff: _Affine, g: np.ndarray, P: np.ndarray, S: np.ndarray, r: float, solver: str) -> np.ndarray:
    """The gains certified with ``P``, ``S`` fixed at radius ``r``, the margin maximised (``g`` is one)."""
    ng, base = g.size, g - aff.g0
    prog = LMIProgram(f"all gains with the Lyapunov matrices fixed, radius {r:g}")
    prog.matrix("dg", ng, 1)
    prog.scalar("e1")
    prog.scalar("e2")
    r2 = float(r) ** 2

    def aff_expr(v, o, key):
        expr = o.c(aff.M0[key] + sum(d * B[key] for d, B in zip(base, aff.basis)))
        for i in range(ng):
            expr = expr + v.dg[i, 0] * o.c(aff.basis[i][key])
        return expr

    def petersen(L, X, H, U, e, o):
        LX = o.mm(o.c(L), X)
        return o.sym([[-o.c(L), LX.T, H.T], [-o.c(L) + e * r2 * o.c(L @ U @ U.T @ L), None],
                      [-e * o.eye(H.shape[0])]], name="Petersen")

    prog.lmi("within the trial, P fixed",
             lambda v, o: petersen(P, aff_expr(v, o, "A"), aff_expr(v, o, "F"), aff.M0["D0"], v.e1, o))
    prog.lmi("along the trial, S fixed",
             lambda v, o: petersen(S, aff_expr(v, o, "Xi0"), aff_expr(v, o, "H"), aff.M0["E"], v.e2, o))
    prog.positive("e1 > 0", lambda v, o: v.e1 * o.eye(1))
    prog.positive("e2 > 0", lambda v, o: v.e2 * o.eye(1))
    return g + prog.solve(solver=solver).values["dg"].ravel()


def _radius(process: BatchProcess, law: Any, tol: float) -> float:
    """The certified radius, 0 where the law is not a valid one for the process or the solver fails."""
    try:
        return certified_radius(process, law.check(process), tol=tol)
    except (ValueError, NumericalFailureError):
        return 0.0


def _groups(process: BatchProcess, law: Any) -> list[tuple[str, ...]]:
    """The gains stepped together: all of them where the certificate is affine in them jointly (the direct
    law), else the loop's within a trial, then the learning gains (the indirect law, whose learning gains
    reach the plant through ``K1``)."""
    try:
        _Affine(process, law, law.GAINS)
        return [law.GAINS]
    except DesignError:
        return [law.inner.GAINS, ("K3", "K4")]


def _iterate(process: BatchProcess, aff: _Affine, r: float, tol: float, solver: str) -> tuple | str:
    """One iteration on ``aff``'s gains: ``(law, certified radius, step)`` if it improves on ``r`` by more
    than ``tol``, else why not."""
    reason = ""
    g = aff.g0
    for inside in INSIDE:       # a stall just inside the radius is retried from deeper inside
        try:
            P, S = _lyapunov(aff, g, r * (1 - inside), solver)
            proposed = _gains_step(aff, g, P, S, r * (1 - inside), solver)
        except (InfeasibleDesignError, NumericalFailureError) as exc:
            reason = f"a step has no solution: {exc}"
            continue
        best, step = _line_search(process, aff, g, proposed - g, tol)
        if best > r * (1 + tol):
            return aff.law_at(g + step * (proposed - g)), best, step
        reason = f"the radius grew by less than tol = {tol:g}"
    return reason


def _line_search(process: BatchProcess, aff: _Affine, g: np.ndarray, change: np.ndarray,
                 tol: float) -> tuple[float, float]:
    """The certified radius along ``g + step * change``, the step doubled from 1 while it grows."""
    best, best_step, step = _radius(process, aff.law_at(g + change), tol), 1.0, 2.0
    while step <= MAX_STEP:
        trial = _radius(process, aff.law_at(g + step * change), tol)
        if trial <= best:
            break
        best, best_step, step = trial, step, 2 * step
    return best, best_step


def joint_design(process: BatchProcess, start: Any = None, *, iterations: int = 25, tol: float = 1e-3,
                 solver: str = "cvxopt") -> JointDesign:
    """All the gains of a learning law (within the trial and the learning gains) improved together for
    the largest radius certified on the loop that runs, by alternating convex steps.

    Parameters
    ----------
    process : BatchProcess
        With an uncertainty description.
    start : DirectLaw or IndirectLaw, or a design result carrying one, optional
        The law to start from; it must be certified at some radius. Default: the direct law designed
        for the largest radius (``design_direct_ilc(process, disturbance="repetitive",
        objective="radius")``), whose loop within a trial comes from the delay-free joint LMI (68).
    iterations : int
        At most this many iterations; the search stops earlier when one improves the certified radius
        by less than ``tol`` (relative).
    tol : float
        Relative accuracy of the certified radii compared, in ``[1e-12, 1)``.

    Returns
    -------
    JointDesign
        ``law`` is the :class:`Design` of the best law, certified at ``law.radius`` (checked by
        :func:`~ilc_control.certify`); ``history`` says what each iteration did.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> jd = ilc.joint_design(proc, iterations=2)
    >>> jd.law.radius > jd.start_radius and jd.iterations == 2
    True
    """
    check_process(process)
    if process.uncertainty is None:
        raise ValueError("process: joint_design maximises the certified radius; this process has no uncertainty"
                         " description (D, Fa, Fb)")
    iterations = as_int("iterations", iterations, minimum=1)
    tol = as_tolerance("tol", tol)
    if start is None:
        from .direct import design_direct_ilc
        start = design_direct_ilc(process, disturbance="repetitive", objective="radius", solver=solver)
    law = as_law(start, (IndirectLaw, DirectLaw), "start").check(process)
    r = _radius(process, law, tol)
    if r <= 0:
        raise InfeasibleDesignError("start: the law is not certified at any radius on the loop that runs;"
                                    " joint_design improves a certified law", status="infeasible")
    groups = _groups(process, law)
    history: list[dict] = [{"iteration": 0, "radius": r, "steps": (), "improved": False, "reason": "start"}]
    for it in range(1, iterations + 1):
        row: dict = {"iteration": it, "radius": r, "steps": (), "improved": False, "reason": None}
        for names in groups:
            aff = _Affine(process, law, names)
            found = _iterate(process, aff, r, tol, solver)
            if isinstance(found, str):
                row["reason"], row["steps"] = found, row["steps"] + (0.0,)
                continue
            law, r, step = found
            row.update(radius=r, steps=row["steps"] + (step,), improved=True, reason=None)
        history.append(row)
        if not row["improved"]:
            break
    kind = "Kd1, Ld, Kd2, Kd3" if isinstance(law, DirectLaw) else "L, K1, K2, K3, K4"
    final = dataclasses.replace(law, source=f"designed: {kind} jointly for the largest certified radius on the loop that runs"
                                 f" ({len(history) - 1} alternating convex iterations), radius {r:.6g}")
    trial = trial_process(learning_loop(final, process, "causal"), *final.learning_gains)
    try:
        sol = trial_lmi(*trial, r).solve(solver=solver)
    except InfeasibleDesignError:       # certified_radius certified r itself; its margin may be thinner than this solve's
        r *= 1 - INSIDE[0]
        sol = trial_lmi(*trial, r).solve(solver=solver)
    checks = {"certified at the radius (certify's LMIs)": certify(process, final, radius=r, search=False).certified}
    design = ilc_design(process, final, sol, lmi="all gains jointly, alternating convex steps, causal loop", radius=r,
                        disturbance="repetitive", level="gamma", checks=checks,
                        measures={"start_radius": history[0]["radius"], "iterations": float(len(history) - 1)},
                        model="causal")
    return JointDesign(law=design, start_radius=history[0]["radius"], history=tuple(history))
