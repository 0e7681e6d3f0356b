"""The LMIs of the certificates for the loop that runs (see :mod:`ilc_control.analysis.robust` and :mod:`ilc_control.analysis.certificates`)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.linalg import matrix_balance

from ..exceptions import DesignError, NumericalFailureError
from ..laws.causal import UncertainLoop
from ..lmi import LMIProgram
from .coordinates import _lyapunov_factor, balanced, lyapunov_coordinates
from .stability import analyse_xi

__all__ = ["robust_stability_lmi", "solve_loop_lmi", "solve_balanced", "balanced", "lyapunov_coordinates",
           "solve_trial_lmi", "trial_lmi_solution", "trial_lmi_moved", "robust_lyapunov_moved",
           "switched_stability_lmi", "trial_lmi", "stability_radius_lmi", "trial_radius_lmi",
           "stabilisability_radius_lmi", "P_BOUND", "RADIUS_BOUND", "S_CAP"]

#: bound on Q = P^-1 in the H-infinity LMI (not homogeneous), as W <= 1e4 I in Theorem 1 (ERRATA A9)
P_BOUND = 1e4
#: bound on the Lyapunov variable of the radius programs. Their multiplier is fixed (eps = 1), so the
#: scale of P is no longer free, and at the largest radius P grows: 1e4 was active and moved the value
#: outside 1e-3 at tau = 10 and 20; 1e8 is not active on the case study or the random plants tested.
RADIUS_BOUND = 1e8
#: the largest radius a radius program looks for (s = r^2 <= S_CAP): a value there means "at least"
S_CAP = 1e6


# -- the systems ------------------------------------------------------------------------------

def _trial_measure(Xi: np.ndarray, n_state: int, frequencies: int) -> float:
    pt = analyse_xi(Xi[:n_state, :n_state], Xi[:n_state, n_state:], Xi[n_state:, :n_state],
                    Xi[n_state:, n_state:], frequencies=frequencies)
    return max(pt.state_radius, pt.pass_radius, pt.max_rho_G)


def _radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


# -- the LMIs ---------------------------------------------------------------------------------

def robust_stability_lmi(loop: UncertainLoop, radius: float, *, hinf: bool | str = False) -> LMIProgram:
    """Quadratic stability of ``A + D0 Delta F``, ``||Delta|| <= radius``; with ``hinf`` also the level d -> y.

    Stability: ``P > 0``, ``eps > 0``, ``[[-P + eps F'F, 0, A'P], [0, -eps I, r D0'P], [PA, r PD0, -P]] < 0``,
    solved in its compact form ``[[A'PA - P + eps F'F, r A'P D0], [., r^2 D0'P D0 - eps I]] < 0``.
    The level (``hinf="primal"``) adds ``C'C`` and the disturbance column to the stability LMI; in
    dual variables ``Q = P^-1`` (``hinf="dual"`` or True), the form of Theorem 1 (14) with the gains
    fixed, it is better conditioned for some loops and worse for others:
    ``[[-Q, AQ, Bd, 0, eps r D0], [., -Q, 0, QC', QF'], [., ., -rho I, 0, 0], [., ., ., -I, 0], [., eps]]``.
    """
    A, D0, F, Bd, C = loop.A, radius * loop.D0, loop.F, loop.Bd, loop.C
    N, q, nd, p = A.shape[0], D0.shape[1], Bd.shape[1], C.shape[0]
    prog = LMIProgram("robust stability of the causal loop" + (" with H-infinity level" if hinf else ""))
    prog.symmetric("P", N)
    prog.scalar("eps")
    if not hinf:
        # the Schur complement of the -P block of [[-P + eps F'F, 0, A'P], [0, -eps I, D0'P], [PA, PD0, -P]]:
        # size N + q instead of 2N + q, the same verdicts, 1.2-3.6x faster per solve
        def lmi(v, o):
            PA, PD = o.mm(v.P, o.c(A)), o.mm(v.P, o.c(D0))
            return o.sym([[o.mm(o.c(A.T), PA) - v.P + v.eps * o.c(F.T @ F), o.mm(o.c(A.T), PD)],
                          [o.mm(o.c(D0.T), PD) - v.eps * o.eye(q)]], name="robust stability")

        prog.lmi("robust stability", lmi)
        prog.positive("P > 0", lambda v, o: v.P)
        prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
        prog.bound("P <= I", lambda v, o: v.P, 1.0)        # homogeneous: normalise
        return prog
    prog.scalar("rho")
    if hinf == "primal":
        def primal(v, o):
            top = -v.P + v.eps * o.c(F.T @ F) + o.c(C.T @ C)
            PA, PD, PB = o.mm(v.P, o.c(A)), o.mm(v.P, o.c(D0)), o.mm(v.P, o.c(Bd))
            return o.sym([[top, None, None, PA.T], [-v.eps * o.eye(q), None, PD.T],
                          [-v.rho * o.eye(nd), PB.T], [-v.P]], name="bounded real lemma")

        prog.lmi("bounded real lemma", primal)
        prog.positive("P > 0", lambda v, o: v.P)
        prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
        prog.bound("P <= 1e8 I", lambda v, o: v.P, 1e8)
        return prog

    def brl(v, o):
        Q = v.P                                             # here P stands for Q = P^-1
        return o.sym([[-Q, o.mm(o.c(A), Q), o.c(Bd), None, v.eps * o.c(D0)],
                      [-Q, None, o.mm(Q, o.c(C.T)), o.mm(Q, o.c(F.T))],
                      [-v.rho * o.eye(nd), None, None],
                      [-o.eye(p), None],
                      [-v.eps * o.eye(q)]], name="bounded real lemma")

    prog.lmi("bounded real lemma", brl)
    prog.positive("Q > 0", lambda v, o: v.P)
    prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.bound(f"Q <= {P_BOUND:g} I", lambda v, o: v.P, P_BOUND)
    return prog


def switched_stability_lmi(loops: list[UncertainLoop], radius: float, *, common: bool = True) -> LMIProgram:
    """Quadratic stability of a loop that switches among ``loops`` (one state space) at every sample, for
    every ``||Delta|| <= radius``: one ``P`` common to all, an S-procedure multiplier ``eps_i`` for each,
    each loop's LMI of :func:`robust_stability_lmi` (``V = z'Pz`` decreases whatever the sequence).

    ``common=False``: each loop its own ``P_i`` (the loops of a delay constant within the trial, posed as one
    program: the LMIs over the delay vertices)."""
    prog = LMIProgram(f"{'switched ' if common else ''}robust stability over {len(loops)} loops")
    if common:
        prog.symmetric("P", loops[0].A.shape[0])
    for i, loop in enumerate(loops):
        A, D0, F = loop.A, radius * loop.D0, loop.F
        q = D0.shape[1]
        prog.scalar(f"eps{i}")
        name = "P" if common else f"P{i}"
        if not common:
            prog.symmetric(name, A.shape[0])

        def lmi(v, o, A=A, D0=D0, F=F, q=q, i=i, name=name):
            eps, P = getattr(v, f"eps{i}"), getattr(v, name)
            PA, PD = o.mm(P, o.c(A)), o.mm(P, o.c(D0))
            return o.sym([[o.mm(o.c(A.T), PA) - P + eps * o.c(F.T @ F), o.mm(o.c(A.T), PD)],
                          [o.mm(o.c(D0.T), PD) - eps * o.eye(q)]], name=f"robust stability, loop {i}")

        def positive(v, o, i=i):
            return getattr(v, f"eps{i}") * o.eye(1)

        prog.lmi(f"robust stability, loop {i}", lmi)
        prog.positive(f"eps{i} > 0", positive)
        if not common:
            def own(v: Any, o: Any, name: str = name) -> Any:
                return getattr(v, name)

            prog.positive(f"{name} > 0", own)
            prog.bound(f"{name} <= I", own, 1.0)       # each homogeneous
    if common:
        prog.positive("P > 0", lambda v, o: v.P)
        prog.bound("P <= I", lambda v, o: v.P, 1.0)
    return prog


def trial_lmi(Xi0: np.ndarray, E: np.ndarray, H: np.ndarray, n_state: int, radius: float,
              rate: float = 1.0) -> LMIProgram:
    """(30) with ``S = diag(S_state, S_pass)`` for every ``Xi0 + E Delta H``, ``||Delta|| <= radius``.

    ``rate < 1``: the pass block decreases by ``rate^2`` from trial to trial,
    ``Xi' S Xi - diag(S_state, rate^2 S_pass) < 0`` (see :mod:`.rate`)."""
    Nx = Xi0.shape[0]
    q = E.shape[1]
    E = radius * E
    prog = LMIProgram("stability along the trial of the causal loop (30)")
    prog.symmetric("S1", n_state)
    prog.symmetric("S2", Nx - n_state)

    def S(v, o):
        return o.block([[v.S1, o.zeros(n_state, Nx - n_state)], [o.zeros(Nx - n_state, n_state), v.S2]])

    def lmi(v, o):
        # the compact (Schur) form, as in robust_stability_lmi
        SX, SE = o.mm(S(v, o), o.c(Xi0)), o.mm(S(v, o), o.c(E))
        target = S(v, o) if rate == 1.0 else o.block(
            [[v.S1, o.zeros(n_state, Nx - n_state)], [o.zeros(Nx - n_state, n_state), rate ** 2 * v.S2]])
        return o.sym([[o.mm(o.c(Xi0.T), SX) - target + v.eps * o.c(H.T @ H), o.mm(o.c(Xi0.T), SE)],
                      [o.mm(o.c(E.T), SE) - v.eps * o.eye(q)]], name="(30)")

    prog.scalar("eps")
    prog.lmi("(30) over the ball", lmi)
    prog.positive("S > 0", S)
    prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.bound("S <= I", S, 1.0)
    return prog


def solve_trial_lmi(Xi0: np.ndarray, E: np.ndarray, H: np.ndarray, n_state: int, radius: float,
                    rate: float = 1.0) -> Any:
    """:func:`trial_lmi_solution`, or None where it has no solution or every solve broke down (the
    certificates' reading: nothing certified)."""
    try:
        return trial_lmi_solution(Xi0, E, H, n_state, radius, rate)
    except DesignError:
        return None


def trial_lmi_solution(Xi0: np.ndarray, E: np.ndarray, H: np.ndarray, n_state: int, radius: float,
                       rate: float = 1.0, **kwargs: Any) -> Any:
    """:func:`trial_lmi_moved`'s solution with ``S1``, ``S2`` in the coordinates posed (``N^T S' N``, a
    congruence: the LMI holds there as in the coordinates solved), which the rate's constant reads."""
    sol, N = trial_lmi_moved(Xi0, E, H, n_state, radius, rate, **kwargs)
    if N is None:
        return sol
    values = dict(sol.values)
    for name, sl in (("S1", slice(0, n_state)), ("S2", slice(n_state, None))):
        values[name] = N[sl, sl].T @ sol.values[name] @ N[sl, sl]
    return dataclasses.replace(sol, values=values)


def trial_lmi_moved(Xi0: np.ndarray, E: np.ndarray, H: np.ndarray, n_state: int, radius: float,
                    rate: float = 1.0, **kwargs: Any) -> tuple[Any, np.ndarray | None]:
    """:func:`trial_lmi` solved (``kwargs`` to its ``solve``), and the coordinates ``z' = N z`` it was solved in
    (None: as posed). A solver breakdown is retried, as :func:`solve_balanced` does for a loop, in
    coordinates that keep its block structure ``S = diag(S_state, S_pass)``: ``Xi0 -> N Xi0 N^-1``,
    ``E -> N E``, ``H -> H N^-1`` with ``N`` block diagonal, first the balancing of ``Xi0`` (diagonal, powers
    of 2), then ``diag(R_state, R_pass)``, the Lyapunov factors of the two diagonal blocks (each stable
    wherever the 2D system is). Raises as :meth:`LMIProgram.solve` does: an infeasibility at once, a
    breakdown once every form broke down."""
    posed: list[np.ndarray] = []            # N of the last program built: the one solved

    def moved(Ni: np.ndarray, N: np.ndarray) -> LMIProgram:
        posed.append(N)
        return trial_lmi(N @ Xi0 @ Ni, N @ E, H @ Ni, n_state, radius, rate)

    def balancing() -> LMIProgram:
        d = matrix_balance(Xi0, permute=False, separate=True)[1][0]
        return moved(np.diag(d), np.diag(1.0 / d))

    def lyapunov() -> LMIProgram | None:
        from scipy.linalg import block_diag

        Rs = [_lyapunov_factor(Xi0[sl, sl]) for sl in (slice(0, n_state), slice(n_state, None))]
        if any(R is None for R in Rs):
            return None
        R = block_diag(*Rs)
        return moved(np.linalg.inv(R), R)

    sol = _first_solution([lambda: trial_lmi(Xi0, E, H, n_state, radius, rate), balancing, lyapunov], **kwargs)
    return sol, (posed[-1] if posed else None)


def _first_solution(builds: list[Any], **kwargs: Any) -> Any:
    """The solution of the first of ``builds`` (each gives the same program in other coordinates, or None
    where there are none) whose solve does not break down; the last breakdown raised if every one does. An
    infeasibility is raised at once: coordinates do not change it."""
    failure: NumericalFailureError | None = None
    for build in builds:
        prog = build()
        if prog is None:
            break
        try:
            return prog.solve(**kwargs)
        except NumericalFailureError as exc:
            failure = exc
    assert failure is not None          # the first build always gives a program
    raise failure


# -- the radius programs: one SDP for the largest radius -----------------------------------------
#
# The S-procedure LMIs above are homogeneous in (Lyapunov variable, multiplier). Divide by eps and
# apply the congruence diag(I, I / r, I): with P -> P r^2 / eps the radius enters only as s = r^2, and
# linearly. The Schur complement of the -P block then gives the compact form of size N + q (instead of
# 2N + q), whose value is the same and whose solves are 1.2-3.6x faster. Its optimum lies on the
# boundary of the feasible set: a value, not a certificate (see ilc_control.analysis.radii).

def stability_radius_lmi(loop: UncertainLoop) -> LMIProgram:
    """``maximise s``: ``[[A'PA - P + s F'F, A'P D0], [D0'PA, D0'P D0 - I]] <= 0``, ``P >= 0``, ``s >= 0``.

    ``sqrt(s*)`` is the largest radius for which :func:`robust_stability_lmi` is feasible.
    """
    A, D0, F = loop.A, loop.D0, loop.F
    N, q = A.shape[0], D0.shape[1]
    prog = LMIProgram("largest radius of robust stability of the causal loop")
    prog.symmetric("P", N)
    prog.scalar("s")

    def lmi(v, o):
        PA, PD = o.mm(v.P, o.c(A)), o.mm(v.P, o.c(D0))
        return o.sym([[o.mm(o.c(A.T), PA) - v.P + v.s * o.c(F.T @ F), o.mm(o.c(A.T), PD)],
                      [o.mm(o.c(D0.T), PD) - o.eye(q)]], name="robust stability (s = r^2)")

    prog.lmi("robust stability (s = r^2)", lmi)
    _radius_constraints(prog, lambda v, o: v.P)
    return prog


def trial_radius_lmi(Xi0: np.ndarray, E: np.ndarray, H: np.ndarray, n_state: int) -> LMIProgram:
    """``maximise s``: (30) over the ball in the compact form, ``S = diag(S_state, S_pass)``:
    ``[[Xi0'S Xi0 - S + s H'H, Xi0'S E], [E'S Xi0, E'S E - I]] <= 0``."""
    Nx, q = Xi0.shape[0], E.shape[1]
    prog = LMIProgram("largest radius of stability along the trial of the causal loop (30)")
    prog.symmetric("S1", n_state)
    prog.symmetric("S2", Nx - n_state)
    prog.scalar("s")

    def S(v, o):
        return o.block([[v.S1, o.zeros(n_state, Nx - n_state)], [o.zeros(Nx - n_state, n_state), v.S2]])

    def lmi(v, o):
        SX, SE = o.mm(S(v, o), o.c(Xi0)), o.mm(S(v, o), o.c(E))
        return o.sym([[o.mm(o.c(Xi0.T), SX) - S(v, o) + v.s * o.c(H.T @ H), o.mm(o.c(Xi0.T), SE)],
                      [o.mm(o.c(E.T), SE) - o.eye(q)]], name="(30) (s = r^2)")

    prog.lmi("(30) over the ball (s = r^2)", lmi)
    _radius_constraints(prog, S)
    return prog


def stabilisability_radius_lmi(Aa: np.ndarray, Ba: np.ndarray, Fx: np.ndarray, Fu: np.ndarray,
                               Da: np.ndarray) -> LMIProgram:
    """``minimise w = 1 / r^2``: quadratic stabilisability of ``Aa + Da Delta Fx``, ``Ba + Da Delta Fu`` by
    ``u = Y Q^-1 x``: ``[[-Q, (Aa Q + Ba Y)', (Fx Q + Fu Y)'], [., -Q + Da Da', 0], [., ., -w I]] <= 0``.

    The bisection's LMI with the congruence diag(I, I, I / r) and its multiplier set to 1 (it is
    homogeneous in (Q, Y, eps)).
    """
    N, m, q = Aa.shape[0], Ba.shape[1], Da.shape[1]
    prog = LMIProgram("largest radius of quadratic stabilisability (full information)")
    prog.symmetric("Q", N)
    prog.matrix("Y", m, N)
    prog.scalar("w")

    def lmi(v, o):
        AQ = o.mm(o.c(Aa), v.Q) + o.mm(o.c(Ba), v.Y)
        FQ = o.mm(o.c(Fx), v.Q) + o.mm(o.c(Fu), v.Y)
        return o.sym([[-v.Q, AQ.T, FQ.T], [-v.Q + o.c(Da @ Da.T), None], [-v.w * o.eye(q)]],
                     name="stabilisability (w = 1/r^2)")

    prog.lmi("stabilisability (w = 1/r^2)", lmi)
    prog.positive("Q >= 0", lambda v, o: v.Q)
    prog.positive("w >= 1 / S_CAP", lambda v, o: (v.w - 1.0 / S_CAP) * o.eye(1))
    prog.bound(f"Q <= {RADIUS_BOUND:g} I", lambda v, o: v.Q, RADIUS_BOUND)
    return prog


def _radius_constraints(prog: LMIProgram, lyapunov: Any) -> None:
    prog.positive("Lyapunov variable >= 0", lyapunov)
    prog.positive("s >= 0", lambda v, o: v.s * o.eye(1))
    prog.bound(f"s <= {S_CAP:g}", lambda v, o: v.s * o.eye(1), S_CAP)
    prog.bound(f"Lyapunov variable <= {RADIUS_BOUND:g} I", lyapunov, RADIUS_BOUND)


def _solve(prog: LMIProgram, **kwargs: Any) -> Any:
    """The certified solution, or None: nothing is certified by an infeasible LMI or a solver failure."""
    try:
        return prog.solve(**kwargs)
    except DesignError:
        return None




def solve_loop_lmi(loop: UncertainLoop, radius: float, **kwargs: Any) -> Any:
    """:func:`robust_stability_lmi` of ``loop`` solved (``kwargs``: ``hinf``, and the solve's own), or None;
    a solver breakdown retried in balanced, then Lyapunov coordinates (:func:`solve_balanced`)."""
    hinf = kwargs.pop("hinf", False)
    try:
        return solve_balanced(lambda loops: robust_stability_lmi(loops[0], radius, hinf=hinf), [loop], **kwargs)
    except DesignError:
        return None


def robust_lyapunov_moved(loop: UncertainLoop, radius: float, **kwargs: Any) -> tuple[np.ndarray, np.ndarray | None]:
    """``P`` of :func:`robust_stability_lmi` at ``radius`` (``kwargs`` to its ``solve``), a breakdown retried by
    :func:`solve_balanced`, and the coordinates ``z' = M z`` it was solved in (None: as posed; there the
    LMI's ``P`` is ``M^-T P' M^-1``)."""
    tried: list[UncertainLoop] = []

    def build(loops: list[UncertainLoop]) -> LMIProgram:
        tried.append(loops[0])
        return robust_stability_lmi(loops[0], radius)

    P = solve_balanced(build, [loop], **kwargs).values["P"]
    # the rung that solved, by how many were built: as posed, balanced (z = diag(s) z'), Lyapunov (z' = R z)
    rung = len(tried) - 1
    if rung == 0:
        return P, None
    if rung == 1:
        return P, np.diag(1.0 / matrix_balance(loop.A, permute=False, separate=True)[1][0])
    return P, _lyapunov_factor(loop.A)


def solve_balanced(build: Any, loops: list[UncertainLoop], *, shared: bool = False, **kwargs: Any) -> Any:
    """``build(loops).solve(**kwargs)``; a solver breakdown (``NumericalFailureError``, not an infeasibility)
    retried with the loops in balanced coordinates, then in Lyapunov coordinates (each loop its own
    change of coordinates, or the first loop's for all where ``shared``: loops of one state space under
    one Lyapunov matrix).

    A similarity leaves quadratic stability and the H-infinity level the same problem, better
    conditioned. The balancing is a diagonal similarity by powers of 2 (scipy's ``matrix_balance``,
    exact in floating point). Measured on a random 2 x 2 plant's loop whose ``A`` has condition number
    1.9e8: the solver ended 'unknown' at every radius from 0.19, and the balanced loop solved at 0.2 with
    margin 2.3e-5. A loop that is far from normal is not helped by a diagonal scaling (another random
    2 x 2 plant: spectral radius 0.146, norm 466, condition number 2.4e10, 'unknown' at every radius,
    balanced too); :func:`lyapunov_coordinates` makes its ``A`` a contraction."""
    def balancing() -> Any:
        scale = matrix_balance(loops[0].A, permute=False, separate=True)[1][0] if shared else None
        return build([balanced(loop, scale) for loop in loops])

    def lyapunov() -> Any:
        R = _lyapunov_factor(loops[0].A) if shared else None
        moved = [lyapunov_coordinates(loop, R) for loop in loops]
        return None if any(m is None for m in moved) else build(moved)

    return _first_solution([lambda: build(loops), balancing, lyapunov], **kwargs)
