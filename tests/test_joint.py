"""All the gains of a law at once for the largest certified radius: joint_design.

Judged apart from the steps that propose the gains: by certify's LMIs, by certified_radius (its own
SDPs), and against the full-information bound no causal controller passes."""

import dataclasses

import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.design.joint import Affine, _groups

# one worker for the module: its joint design (about 30 s) is a module fixture, which each worker would compute
pytestmark = pytest.mark.xdist_group("joint")


@pytest.fixture(scope="module")
def proc():
    return ilc.cases.injection_molding(tau=4)


@pytest.fixture(scope="module")
def start(proc):
    return ilc.design_direct_ilc(proc, disturbance="repetitive", objective="radius")


@pytest.fixture(scope="module")
def joint(proc, start):
    return ilc.joint_design(proc, start, iterations=3)


def test_the_direct_law_designed_jointly_is_certified_further(proc, start, joint):
    radii = [h["radius"] for h in joint.history]
    assert joint.iterations == 3 and all(h["improved"] for h in joint.history[1:])
    assert np.all(np.diff(radii) > 0)                                   # monotone, each iterate kept
    assert joint.start_value == pytest.approx(ilc.certified_radius(proc, start), rel=1e-9)
    # measured 0.7374 -> 0.763 after one iteration, 0.785, 0.798 after three; each value is a bisection to
    # 1e-3 relative on the solver's certificate, so a BLAS kernel may move a step of it by that much
    np.testing.assert_allclose(radii, [0.7374, 0.7632, 0.7848, 0.7983], rtol=4e-3)
    # certified by the certificate's LMIs, judged independently of the steps ...
    assert ilc.certify(proc, joint.law, radius=joint.design.radius, search=False).certified
    assert ilc.certified_radius(proc, joint.law, tol=1e-3) >= joint.design.radius * (1 - 1e-3)
    # ... and no further than any causal controller can be
    assert joint.design.radius < ilc.stabilisability_radius(proc, tol=1e-2)
    # the loop within the trial moved too: past what the delay-free joint LMI's loop is certified for
    assert ilc.certified_radius(proc, joint.law, part="inner") > ilc.certified_radius(proc, start, part="inner")
    assert isinstance(joint.law, ilc.DirectLaw) and "jointly" in joint.law.source
    assert "3 iterations" in repr(joint)


def test_the_certificate_is_affine_in_the_direct_gains_but_not_in_all_indirect_ones(proc, start):
    law = start.law
    aff = Affine(proc, law, law.GAINS)
    dg = np.random.default_rng(7).normal(size=aff.g0.size)
    exact, _ = aff.matrices(aff.g0 + dg)
    for key, value in aff.at(dg).items():
        np.testing.assert_allclose(value, exact[key], atol=1e-10 * (1 + np.abs(exact[key]).max()))
    assert _groups(proc, law) == [law.GAINS]
    indirect = ilc.cases.paper_gains(2, "indirect")
    with pytest.raises(ilc.DesignError, match="not affine"):
        Affine(proc, indirect, indirect.GAINS)
    assert _groups(proc, indirect) == [("L", "K1", "K2"), ("K3", "K4")]


def test_the_indirect_law_steps_its_two_groups_in_turn(proc):
    start = ilc.design_indirect_ilc(proc, ilc.design_inner_loop(proc), disturbance="repetitive", objective="radius")
    jd = ilc.joint_design(proc, start, iterations=1)
    assert len(jd.history[1]["steps"]) == 2 and jd.history[1]["improved"]
    assert jd.design.radius > jd.start_value
    assert ilc.certify(proc, jd.law, radius=jd.design.radius, search=False).certified


def test_the_rate_objective_is_certified_faster():
    proc = ilc.cases.injection_molding(tau=4)
    proc = dataclasses.replace(proc, uncertainty=dataclasses.replace(proc.uncertainty, radius=0.5))
    jd = ilc.joint_design(proc, objective="rate", iterations=1)
    assert jd.objective == "rate" and jd.history[1]["improved"] and jd.value < jd.start_value - 1e-3
    # judged apart from the steps: the certificate's bisection and certify, at the radius asked
    judged = ilc.certified_rate(proc, jd.law, radius=0.5, tol=1e-4)
    assert judged.rate <= jd.design.measures["rate"] + 1e-4 and jd.design.radius == 0.5
    assert ilc.certify(proc, jd.law, radius=0.5, search=False).certified
    # no faster than the learning-gains-only design could be improved on: it started there
    assert jd.start_value == pytest.approx(ilc.certified_rate(
        proc, ilc.design_direct_ilc(proc, disturbance="repetitive", objective="rate"), tol=2.5e-4).rate, abs=1e-12)


def test_bad_input(proc, start):
    nominal = ilc.BatchProcess(plant=proc.plant, Bd=proc.Bd, tau=4, alpha=proc.alpha, reference=proc.reference)
    with pytest.raises(ValueError, match="no uncertainty"):
        ilc.joint_design(nominal, start)
    with pytest.raises(ValueError, match="iterations"):
        ilc.joint_design(proc, start, iterations=0)
    with pytest.raises(TypeError, match="iterations"):
        ilc.joint_design(proc, start, iterations=1.5)
    with pytest.raises(ValueError, match="tol"):
        ilc.joint_design(proc, start, tol=2.0)
    with pytest.raises(TypeError, match="start"):
        ilc.joint_design(proc, "law")
    with pytest.raises(TypeError, match="start"):
        ilc.joint_design(proc, ilc.cases.paper_gains(2, "indirect").inner)
    with pytest.raises(ValueError, match="objective"):
        ilc.joint_design(proc, start, objective="speed")
    with pytest.raises(ValueError, match="finds the radius"):
        ilc.joint_design(proc, start, radius=0.3)
    with pytest.raises(ValueError, match="radius"):
        ilc.joint_design(proc, start, objective="rate", radius=-0.1)
    with pytest.raises(TypeError, match="process"):
        ilc.joint_design("process", start)
    # a law certified at no radius: the learning gain far past what stability along the trial allows
    wild = ilc.DirectLaw(Ld=start.law.Ld, Kd1=start.law.Kd1, Kd2=5.0, Kd3=5.0)
    with pytest.raises(ilc.InfeasibleDesignError, match="not certified at any radius"):
        ilc.joint_design(proc, wild)


def test_every_door_that_takes_a_law_takes_the_joint_design(proc, joint):
    # the JointDesign carries a Design, which carries the law: certify, the radii and the loops open both
    law = joint.law
    by_joint = ilc.certify(proc, joint, radius=joint.design.radius, search=False)
    by_law = ilc.certify(proc, law, radius=joint.design.radius, search=False)
    assert by_joint.certified and by_joint.margin == pytest.approx(by_law.margin, rel=1e-9)
    assert ilc.certified_radius(proc, joint, tol=1e-2) == pytest.approx(ilc.certified_radius(proc, law, tol=1e-2))
    assert ilc.destabilising_radius(proc, joint) == ilc.destabilising_radius(proc, law)
    np.testing.assert_array_equal(ilc.DirectILCLoop(proc, joint).run(3).rms, ilc.DirectILCLoop(proc, law).run(3).rms)


def test_a_breakdown_in_the_lyapunov_step_is_retried_in_other_coordinates(proc, start, monkeypatch):
    # the guide's rule: a solver breakdown is retried, then reported as a numerical failure. Both solves of
    # the Lyapunov step (the loop's P, the 2D LMI's S) break down as posed, once each step (a stand-in); the
    # retry solves them in other coordinates and the gains step is posed there too, so the step has a
    # solution (before, the iteration ended with "a step has no solution"). Its margin is another one
    # there, so its direction is another: measured, it improved the radius by less than tol (from the
    # 0.737 to 0.763 of the unbroken step). What it returns is certified, judged by certify and
    # certified_radius (neither broken)
    import ilc_control.analysis.causal_lmis as cl
    import ilc_control.design.joint as joint_module

    armed, broken = {"robust": False, "trial": False}, {"robust": 0, "trial": 0}
    real_step = joint_module._lyapunov

    def step(*args, **kwargs):
        armed.update(robust=True, trial=True)
        try:
            return real_step(*args, **kwargs)
        finally:
            armed.update(robust=False, trial=False)

    def breaking_first(real, name):
        def build(*args, **kwargs):
            prog = real(*args, **kwargs)
            if armed[name]:
                armed[name] = False
                broken[name] += 1

                def solve(**_):
                    raise ilc.NumericalFailureError("the solver ended 'unknown' (a stand-in)")
                prog.solve = solve
            return prog
        return build

    monkeypatch.setattr(joint_module, "_lyapunov", step)
    monkeypatch.setattr(cl, "robust_stability_lmi", breaking_first(cl.robust_stability_lmi, "robust"))
    monkeypatch.setattr(cl, "trial_lmi", breaking_first(cl.trial_lmi, "trial"))
    jd = ilc.joint_design(proc, start, iterations=1)
    assert broken["robust"] >= 1 and broken["trial"] >= 1
    reason = jd.history[1]["reason"] or ""
    assert "no solution" not in reason and "stand-in" not in reason
    assert jd.design.radius >= jd.start_value * (1 - 1e-3)
    monkeypatch.undo()
    assert ilc.certify(proc, jd.law, radius=jd.design.radius, search=False).certified
    assert ilc.certified_radius(proc, jd.law, tol=1e-3) >= jd.design.radius * (1 - 1e-3)


def test_the_retried_solves_say_where_they_solved_and_hold_there_and_as_posed(proc, start, monkeypatch):
    # P of the loop and S of the 2D LMI, solved after the posed form broke down, checked by numpy (radius 0:
    # the nominal Lyapunov inequalities) in the coordinates returned and, by the congruence, as posed; the
    # affine matrices the gains step reads, moved there, are the loop's own moved; every form broken: a
    # numerical failure, not an infeasibility
    import ilc_control.analysis.causal_lmis as cl
    from breakdowns import breaking

    def negative(X):
        return np.max(np.linalg.eigvalsh((X + X.T) / 2)) < 0

    loop = start.law.uncertain_loop(proc, "causal", "natural")
    monkeypatch.setattr(cl, "robust_stability_lmi", breaking(cl.robust_stability_lmi, [], 1))
    P, M = cl.robust_lyapunov_moved(loop, 0.0)
    assert M is not None            # not as posed: the posed form broke down
    A = M @ loop.A @ np.linalg.inv(M)
    assert negative(A.T @ P @ A - P) and negative(-P)
    assert negative(loop.A.T @ (M.T @ P @ M) @ loop.A - M.T @ P @ M)
    aff = Affine(proc, start.law, start.law.GAINS)      # the 2D LMI on the state the gains step reads
    Xi0, E, H, ns = aff.M0["Xi0"], aff.M0["E"], aff.M0["H"], aff.ns
    monkeypatch.setattr(cl, "trial_lmi", breaking(cl.trial_lmi, [], 1))
    sol, N = cl.trial_lmi_moved(Xi0, E, H, ns, 0.0)
    assert N is not None and np.count_nonzero(N[:ns, ns:]) == 0 == np.count_nonzero(N[ns:, :ns])
    S = np.block([[sol.values["S1"], np.zeros((ns, Xi0.shape[0] - ns))],
                  [np.zeros((Xi0.shape[0] - ns, ns)), sol.values["S2"]]])
    X = N @ Xi0 @ np.linalg.inv(N)
    assert negative(X.T @ S @ X - S) and negative(-S)
    assert negative(Xi0.T @ (N.T @ S @ N) @ Xi0 - N.T @ S @ N)
    there = aff.moved(M, N).at(np.full(aff.g0.size, 0.1))
    here = aff.at(np.full(aff.g0.size, 0.1))
    np.testing.assert_allclose(there["A"], M @ here["A"] @ np.linalg.inv(M), atol=1e-9)
    np.testing.assert_allclose(there["Xi0"], N @ here["Xi0"] @ np.linalg.inv(N), atol=1e-9)
    np.testing.assert_allclose(there["F"] @ M, here["F"], atol=1e-9)
    monkeypatch.setattr(cl, "robust_stability_lmi", breaking(cl.robust_stability_lmi, [], 10))
    with pytest.raises(ilc.NumericalFailureError, match="stand-in"):
        cl.robust_lyapunov_moved(loop, 0.0)
    monkeypatch.setattr(cl, "trial_lmi", breaking(cl.trial_lmi, [], 10))
    with pytest.raises(ilc.NumericalFailureError, match="stand-in"):
        cl.trial_lmi_moved(Xi0, E, H, ns, 0.0)
