"""The inner loop chosen for the learning: codesign_indirect."""

import numpy as np
import pytest

import ilc_control as ilc


@pytest.fixture(scope="module")
def proc():
    return ilc.cases.injection_molding(tau=4)


@pytest.fixture(scope="module")
def rate_codesign(proc):
    return ilc.codesign_indirect(proc, radius=0.5, inner_radii=[0.5, 0.55])


def test_choosing_the_inner_loop_certifies_a_faster_rate(proc, rate_codesign):
    cd = rate_codesign
    first, second = cd.history
    # the first candidate is the plain chain: Theorem 1 at the law's radius, then the rate objective
    plain = ilc.design_indirect_ilc(proc, ilc.design_inner_loop(proc, radius=0.5, structure="predictor"),
                                    disturbance="repetitive", radius=0.5, objective="rate")
    assert first["rate"] == pytest.approx(plain.measures["rate"], abs=1e-12)
    assert second["improved"] and second["rate"] < first["rate"] - 0.02
    assert cd.inner.radius == 0.55 and cd.iterations == 2
    # judged independently by the along-the-trial certificate of the loop that runs, at the law's radius
    rate = ilc.certified_rate(proc, cd.law, radius=0.5, tol=1e-3)
    assert rate.rate <= second["rate"] + 1e-9
    assert rate.rate < ilc.certified_rate(proc, plain.law, radius=0.5, tol=1e-3).rate - 0.02
    # the price is paid within the trial: the inner loop's d -> y level grows
    assert second["gamma"] > first["gamma"]
    assert "0.55" in repr(cd)


def test_a_candidate_without_a_design_is_recorded_with_its_reason(proc):
    # the predictor structure is not certified at radius 0.8 at tau = 4: the search says so and goes on
    cd = ilc.codesign_indirect(proc, radius=0.5, inner_radii=[0.8, 0.5])
    bad, good = cd.history
    assert np.isnan(bad["rate"]) and "not" in bad["reason"] and not bad["improved"]
    assert good["improved"] and cd.inner.radius == 0.5


def test_the_nominal_rate_objective_keeps_the_fastest_model_and_stays_certified(proc):
    cd = ilc.codesign_indirect(proc, radius=0.5, objective="nominal_rate", inner_radii=[0.5, 0.55])
    first, second = cd.history
    rates = [first["nominal_rate"], second["nominal_rate"]]
    assert cd.design.measures["nominal_rate"] == min(rates) and cd.inner.radius == [0.5, 0.55][int(np.argmin(rates))]
    # the model's rate holds in the certificate's own LMI, and the ball stays stable along the trial
    assert ilc.certified_rate(proc, cd.law, radius=0.0, tol=1e-3).rate <= min(rates) + 1e-3
    assert ilc.certify(proc, cd.law, radius=0.5, search=False).certified
    assert set(first) == {"inner_radius", "nominal_rate", "gamma", "trials_to_1%", "improved", "reason"}


def test_the_radius_objective_keeps_the_widest(proc):
    cd = ilc.codesign_indirect(proc, objective="radius", inner_radii=[0.5, 0.6])
    radii = [h["radius"] for h in cd.history]
    assert cd.design.radius == max(radii)
    assert ilc.certify(proc, cd.law, radius=cd.design.radius * (1 - 1e-3), search=False).certified


@pytest.mark.parametrize("kwargs, match", [
    (dict(objective="speed"), "objective"),
    (dict(objective="radius", radius=0.3), "finds the radius itself"),
    (dict(objective="radius", disturbance="none"), "repetitive"),
    (dict(radius=0.5, inner_radii=[0.4]), "at least 0.5 \\(the law's radius\\)"),
    (dict(radius=0.5, inner_radii=[]), "at least 0.5"),
    (dict(objective="radius", inner_radii=[-0.1]), "at least 0"),
    (dict(disturbance="nonrepetitive"), "disturbance"),
])
def test_bad_input(proc, kwargs, match):
    with pytest.raises(ValueError, match=match):
        ilc.codesign_indirect(proc, **kwargs)
