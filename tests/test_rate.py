"""The certified learning rate, and learning gains designed for a rate or a radius.

The numbers checked come from elsewhere than the code under test: simulations of the loop
(python-control-checked kernels) for the rate's bound, the certificate's own LMI and bisections
for the designs, closed forms for the trial counts."""

import dataclasses
import math
import warnings

import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.analysis.rate import Rate, rate_certificate


def _with_radius(proc, r):
    return dataclasses.replace(proc, uncertainty=dataclasses.replace(proc.uncertainty, radius=r))


@pytest.fixture(scope="module")
def proc01():
    return _with_radius(ilc.cases.injection_molding(tau=4), 0.1)


@pytest.fixture(scope="module")
def inner():
    return ilc.design_inner_loop(ilc.cases.injection_molding(tau=4))


def _rms_ratios(proc, law, trials=20):
    """RMS of trial k over trial 0, for k >= 1: the extreme constant kappas, 20 repeated draws, none;
    with and without the repetitive disturbance (it cancels from trial to trial)."""
    Loop = ilc.ILCLoop if isinstance(law, ilc.IndirectLaw) else ilc.DirectILCLoop
    r = proc.radius
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.DivergenceWarning)
        for mode, kw in (("fixed", {"kappa": r}), ("fixed", {"kappa": -r}),
                         ("repeated", {"realisations": 20, "seed": 3}), ("none", {})):
            for dist in ("none", "repetitive"):
                rms = np.atleast_2d(Loop(proc, law).run(trials, uncertainty=mode, disturbance=dist, keep="rms",
                                                        **kw).rms)
                out.append(rms[:, 1:] / rms[:, :1])
    return np.vstack(out)


@pytest.mark.parametrize("case,law", [(1, "indirect"), (2, "direct")])
def test_certified_rate_bounds_the_simulated_decay(proc01, case, law):
    gains = ilc.cases.paper_gains(case, law)
    rate = ilc.certified_rate(proc01, gains, tol=1e-3)
    assert rate.certified and 0 < rate.rate < 1
    ratios = _rms_ratios(proc01, gains)
    k = np.arange(1, ratios.shape[1] + 1)
    bound = rate.constant * rate.rate ** k
    # the worst realisation found decays no slower than the certificate says ...
    assert np.all(ratios <= bound * (1 + 1e-9))
    # ... and the bound is not vacuous: some realisation comes within a factor 2 of it
    assert np.max(ratios / bound) > 0.5


def test_trials_to_closed_form():
    r = Rate(0.5, 1.0, 0.1, 1e-3)
    assert r.trials_to(0.01) == 7          # 0.5**7 = 0.0078 <= 0.01 < 0.5**6
    assert r.trials_to(0.001) == 10        # 0.5**10 = 0.00098
    assert Rate(0.5, 4.0, 0.1, 1e-3).trials_to(0.01) == math.ceil(math.log(0.01 / 4) / math.log(0.5))
    assert Rate(1.0, 1.0, 0.1, 1e-3).trials_to(0.01) is None
    assert Rate(None, float("inf"), 0.1, 1e-3).trials_to(0.01) is None
    with pytest.raises(ValueError, match="fraction"):
        r.trials_to(-1)


def test_rate_objective_beats_the_feasibility_design(inner):
    proc = ilc.cases.injection_molding(tau=4)
    fast = ilc.design_indirect_ilc(proc, inner, disturbance="repetitive", objective="rate")
    plain = ilc.design_indirect_ilc(proc, inner, disturbance="repetitive")
    assert all(fast.checks.values()) and fast.radius == proc.radius
    # the rate it carries holds in the certificate's own LMI, and no slower rate is claimed
    assert rate_certificate(proc, fast, fast.measures["rate"]).certified
    judged = ilc.certified_rate(proc, fast, tol=1e-3)
    assert judged.rate <= fast.measures["rate"] + 1e-3
    # the feasibility design (Theorem 3) is certified at radius 0.5 with a slower rate
    slow = ilc.certified_rate(proc, plain, tol=1e-3)
    assert slow.certified and judged.rate < slow.rate
    assert ilc.certify(proc, fast, search=False).certified
    assert fast.measures["trials_to_1%"] == Rate(fast.measures["rate"], fast.measures["rate_constant"],
                                                 0.5, 0).trials_to(0.01)


def test_radius_objective_reaches_past_the_feasibility_design(inner):
    proc = ilc.cases.injection_molding(tau=4)
    wide = ilc.design_indirect_ilc(proc, inner, disturbance="repetitive", objective="radius")
    plain = ilc.design_indirect_ilc(proc, inner, disturbance="repetitive")
    assert all(wide.checks.values())
    assert ilc.certify(proc, wide, radius=wide.radius, search=False).certified
    # the full law is certified no further than its inner loop, and the design gets there
    inner_r = ilc.certified_radius(proc, inner, part="inner")
    assert wide.radius <= inner_r * (1 + 1e-3)
    assert wide.radius > ilc.certified_radius(proc, plain, tol=1e-2)


def test_direct_law_rate_objective():
    proc = ilc.cases.injection_molding(tau=4)
    d = ilc.design_direct_ilc(proc, disturbance="repetitive", objective="rate")
    assert all(d.checks.values()) and isinstance(d.law, ilc.DirectLaw)
    assert ilc.certify(proc, d, search=False).certified
    assert ilc.certified_rate(proc, d, tol=1e-3).rate <= d.measures["rate"] + 1e-3


def test_nominal_rate_objective_learns_the_case_study_in_eight_trials_and_stays_certified():
    # the target: injection molding, tau 4, radius 0.5, a certified law at 1 % of the reference
    # level within 8 trials (mean of 50 realisations of repeated uncertainty, repetitive disturbance)
    proc = _with_radius(ilc.cases.injection_molding(tau=4), 0.5)
    d = ilc.design_direct_ilc(proc, disturbance="repetitive", objective="nominal_rate")
    fast = ilc.design_direct_ilc(proc, disturbance="repetitive", objective="rate")
    assert all(d.checks.values()) and d.radius == 0.5
    # certified over the ball by the certificate's own LMI, judged apart from the design
    assert ilc.certify(proc, d, search=False).certified
    assert ilc.certified_rate(proc, d, tol=1e-3).rate <= d.measures["rate"] + 1e-3 < 1
    # the model's rate holds in the certificate's LMI; the rate design's gains are feasible for this
    # program (its W certifies both LMIs at its rate), so the model's rate is no slower than theirs
    model = ilc.certified_rate(proc, d, radius=0.0, tol=1e-3)
    assert model.rate <= d.measures["nominal_rate"] + 1e-3
    assert d.measures["nominal_rate"] <= fast.measures["rate"] + 5e-3
    # the model's certified rate bounds its simulated decay (no uncertainty, no disturbance)
    rms = ilc.DirectILCLoop(proc, d).run(20, uncertainty="none", disturbance="none", keep="rms").rms
    k = np.arange(1, 20)
    assert np.all(rms[1:] / rms[0] <= model.constant * model.rate ** k * (1 + 1e-9))
    run = dict(uncertainty="repeated", disturbance="repetitive", realisations=50, seed=0, keep="rms")
    level = 0.01 * proc.reference_level
    quick = ilc.metrics.trials_to(ilc.DirectILCLoop(proc, d).run(20, **run).rms.mean(axis=0), level)
    slow = ilc.metrics.trials_to(ilc.DirectILCLoop(proc, fast).run(20, **run).rms.mean(axis=0), level)
    assert quick <= 8 < slow


def test_tradeoff_is_monotone_and_matches_the_certificate(proc01):
    t = ilc.tradeoff(proc01, ilc.cases.paper_gains(2, "indirect"), [0.0, 0.1, 0.2])
    assert np.all(np.diff(t.rates) >= -1e-9)        # a larger ball cannot be learnt faster
    for r, rate, law in zip(t.radii, t.rates, t.laws):
        assert rate_certificate(proc01, law, float(rate), radius=float(r)).certified
    cplt = t.plot()
    ax = cplt.axes[0, 0]
    assert ax.get_xlabel() == "uncertainty radius" and len(cplt.lines[0, 0]) >= 1


@pytest.mark.parametrize("kwargs,exc,match", [
    ({"objective": "fast", "disturbance": "repetitive"}, ValueError, "objective"),
    ({"objective": "radius", "disturbance": "repetitive", "radius": 0.3}, ValueError, "finds the radius"),
    ({"objective": "radius", "disturbance": "none"}, ValueError, "repetitive"),
    ({"objective": "rate", "disturbance": "nonrepetitive"}, ValueError, "H-infinity"),
    ({"objective": "nominal_rate", "disturbance": "nonrepetitive"}, ValueError, "H-infinity"),
])
def test_bad_objectives(inner, kwargs, exc, match):
    proc = ilc.cases.injection_molding(tau=4)
    with pytest.raises(exc, match=match):
        ilc.design_indirect_ilc(proc, inner, **kwargs)
    with pytest.raises(exc, match=match):
        ilc.design_direct_ilc(proc, **kwargs)


def test_bad_rate_inputs(proc01):
    with pytest.raises(TypeError, match="learning law"):
        ilc.certified_rate(proc01, ilc.cases.paper_gains(2, "indirect").inner)
    with pytest.raises(ValueError, match="rate"):
        rate_certificate(proc01, ilc.cases.paper_gains(2, "indirect"), 1.5)
    with pytest.raises(ValueError, match="tol"):
        ilc.certified_rate(proc01, ilc.cases.paper_gains(2, "indirect"), tol=1e-300)
    with pytest.raises(TypeError, match="radii"):
        ilc.tradeoff(proc01, ilc.cases.paper_gains(2, "indirect"), "0.1")
    with pytest.raises(ValueError, match="radii"):
        ilc.tradeoff(proc01, ilc.cases.paper_gains(2, "indirect"), [-0.1])


def test_a_solver_breakdown_is_a_numerical_failure_not_infeasible(monkeypatch):
    from ilc_control.lmi import LMIProgram

    def broken(self, **kwargs):
        raise ilc.NumericalFailureError(f"{self.title}: the solver broke down (test)", status="failed")

    monkeypatch.setattr(LMIProgram, "solve", broken)
    proc = ilc.cases.injection_molding(tau=4)
    with pytest.raises(ilc.NumericalFailureError, match="broke down"):
        ilc.design_indirect_ilc(proc, ilc.cases.paper_gains(2, "indirect"), disturbance="repetitive",
                                objective="rate")


def test_a_slow_second_order_chain_learns_in_a_handful_of_trials_when_asked_for_speed():
    # the second plant, (0.2 z^-1 + 0.1 z^-2) / (1 - 1.2 z^-1 + 0.5 z^-2), tau 6, radius 0.455 (with
    # lab 5's uncertainty structure and reference): Theorem 3's gains leave a third of the error after
    # 60 trials; the rate objective's certified law reaches 1 % of the reference level within 15
    plant = ilc.plant_from_tf([0, 0.2, 0.1], [1, -1.2, 0.5])
    t = np.arange(101)
    unc = ilc.NormBoundedUncertainty(D=[[1.0], [0.0]], Fa=[[0.05, 0.0]], Fb=[[0.02]], radius=0.455)
    proc = ilc.BatchProcess(plant=plant, Bd=[[0.1], [0.0]], tau=6, alpha=100, reference=np.minimum(t / 30, 1.0),
                            uncertainty=unc, disturbance_amplitude=1.0)
    inner = ilc.design_inner_loop(proc)
    run = dict(uncertainty="repeated", disturbance="repetitive", realisations=10, seed=0)
    slow = ilc.ILCLoop(proc, ilc.design_indirect_ilc(proc, inner, disturbance="repetitive")).run(60, **run)
    fast_design = ilc.design_indirect_ilc(proc, inner, disturbance="repetitive", objective="rate")
    fast = ilc.ILCLoop(proc, fast_design).run(15, **run)
    level = 0.01 * proc.reference_level
    assert slow.rms.mean(axis=0)[-1] > 20 * level
    assert ilc.metrics.trials_to(fast.rms.mean(axis=0), level, sustained=True) <= 15
    # and it is certified at the process's radius, judged independently of the design
    assert ilc.certified_rate(proc, fast_design.law, tol=1e-3).rate < 1


def test_one_objective_vocabulary_names_what_each_design_accepts(inner):
    from ilc_control.design import objectives

    proc = ilc.cases.injection_molding(tau=4)
    every = set(objectives.OBJECTIVES)
    assert set(objectives.INNER) | set(objectives.LEARNING) | set(objectives.JOINT) | set(objectives.CODESIGN) == every
    assert set(objectives.Objective.__args__) == every
    # a name of the vocabulary given to a function that does not take it: what it accepts, and whose it is
    with pytest.raises(ValueError, match=r"design_inner_loop accepts 'gamma', 'radius'; 'rate' \(the fastest"):
        ilc.design_inner_loop(proc, objective="rate")
    with pytest.raises(ValueError, match=r"joint_design accepts 'radius', 'rate'; 'gamma'"):
        ilc.joint_design(proc, ilc.cases.paper_gains(2, "direct"), objective="gamma")
    with pytest.raises(ValueError, match=r"codesign_indirect accepts 'rate', 'nominal_rate', 'radius'; 'feasible'"):
        ilc.codesign_indirect(proc, objective="feasible")
    # a name outside it: every valid one listed
    with pytest.raises(ValueError, match=r"expected one of 'feasible', 'rate', 'nominal_rate', 'radius' for the"
                                         r" learning designs, got 'fast'"):
        ilc.design_indirect_ilc(proc, inner, objective="fast")


def test_a_rate_whose_solves_break_down_is_found_in_other_coordinates_and_its_constant_still_bounds(proc01,
                                                                                                 monkeypatch):
    # every solve of (30) as posed breaks down (a stand-in): the bisection's solves are retried in balanced
    # coordinates, which keep S = diag(S_state, S_pass); S is mapped back to the coordinates posed, so the
    # constant the rate carries is the posed error's
    import ilc_control.analysis.causal_lmis as cl
    from breakdowns import breaking
    from ilc_control.analysis.robust import _trial

    gains = ilc.cases.paper_gains(1, "indirect")
    Xi0, E, H, ns = _trial(proc01, gains, "causal")
    plain = ilc.certified_rate(proc01, gains, tol=1e-2)
    calls = []
    monkeypatch.setattr(cl, "trial_lmi", breaking(cl.trial_lmi, calls, 0,
                                                  when=lambda args: np.array_equal(args[0], Xi0)))
    moved = ilc.certified_rate(proc01, gains, tol=1e-2)
    assert len(calls) >= 2 * 7 and moved.certified and abs(moved.rate - plain.rate) <= 1e-2
    ratios = _rms_ratios(proc01, gains)
    assert np.all(ratios <= moved.constant * moved.rate ** np.arange(1, ratios.shape[1] + 1) * (1 + 1e-9))
    # the mapped S satisfies (30) on the posed Xi0, checked here by numpy (radius 0: the nominal term)
    sol = cl.solve_trial_lmi(Xi0, E, H, ns, 0.0, rate=moved.rate)
    S = np.block([[sol.values["S1"], np.zeros((ns, Xi0.shape[0] - ns))],
                  [np.zeros((Xi0.shape[0] - ns, ns)), sol.values["S2"]]])
    target = S.copy()
    target[ns:, ns:] *= moved.rate ** 2
    assert np.max(np.linalg.eigvalsh(Xi0.T @ S @ Xi0 - target)) < 0
    assert np.min(np.linalg.eigvalsh(S)) > 0
