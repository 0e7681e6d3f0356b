"""Certificates for the loop that runs, checked against python-control, the kernel and simulation."""

import warnings

import control as ct
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.analysis.robust import destabilising_search


@pytest.fixture(scope="module")
def procs():
    return {tau: ilc.cases.injection_molding(tau=tau) for tau in (0, 4, 10)}


@pytest.fixture(scope="module")
def designs(procs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
        inner = ilc.design_inner_loop(procs[4], model="delay_free")
        return {"inner": inner, "thm3": ilc.design_indirect_ilc(procs[4], inner, disturbance="repetitive",
                                                                model="delay_free")}


@pytest.mark.parametrize("tau", [0, 4, 10])
@pytest.mark.parametrize("law", ["indirect", "direct"])
def test_causal_loop_matrices_are_the_running_loop(procs, tau, law):
    # Both realisations at a constant Delta = kappa I, driven by an arbitrary set-point (as the plant
    # feels it), against the time-varying reference loop of python-control (ct.nlsys, shares no code)
    from reference_loops import run_trial
    proc, g = procs[tau], ilc.cases.paper_gains(1 if tau == 10 else 2, law)
    kappa, T = 0.2, procs[tau].samples
    rng = np.random.default_rng(tau)
    w_plant = 100 + 20 * rng.normal(size=T)
    d = 10 * np.sin(np.arange(T))
    W, Kp = (g.K1, g.K2 - g.K1 @ proc.C) if law == "indirect" else (np.eye(1), g.Kd1)
    y_ref, _, _ = run_trial(proc, g.L if law == "indirect" else g.Ld, Kp, np.full(T, kappa),
                            W @ w_plant[None], d[None])
    nat, pt = g.uncertain_loop(proc, frame="natural"), g.uncertain_loop(proc, frame="plant")
    y_pt = ct.forced_response(pt.statespace(kappa), np.arange(T), np.vstack([w_plant, d])).outputs
    scale = np.abs(y_ref).max()
    np.testing.assert_allclose(np.ravel(y_pt), y_ref[0], atol=1e-9 * scale)
    w = np.concatenate([w_plant, np.zeros(tau)])      # natural time: the command issued at t reads w(t + tau)
    dd = np.concatenate([np.zeros(tau), d])
    y_nat = ct.forced_response(nat.statespace(kappa), np.arange(T + tau), np.vstack([w, dd])).outputs
    np.testing.assert_allclose(np.ravel(y_nat)[tau:], y_ref[0], atol=1e-9 * scale)
    # the same closed-loop spectral radius
    assert max(abs(np.linalg.eigvals(nat.A_at(kappa)))) == pytest.approx(
        max(abs(np.linalg.eigvals(pt.A_at(kappa)))), rel=1e-9)


def test_causal_loop_drives_the_kernel(procs):
    # the indirect kernel's trial 2 under kappa = 0.3 is the plant-time loop driven by that trial's set-point
    proc, g = procs[4], ilc.cases.paper_gains(2, "indirect")
    res = ilc.ILCLoop(proc, g).run(trials=3, uncertainty="fixed", kappa=0.3, disturbance="repetitive")
    u = np.vstack([res.setpoints[2], 10 * np.sin(np.arange(proc.samples))])
    y = ct.forced_response(g.uncertain_loop(proc, frame="plant").statespace(0.3), np.arange(proc.samples), u)
    np.testing.assert_allclose(np.ravel(y.outputs), res.outputs[2], atol=1e-9 * np.abs(res.outputs[2]).max())


def test_the_paper_loops_are_not_certified_for_the_loop_that_runs(procs):
    # the paper's Case 3 indirect gains: certified on the delay-free model, broken by a constant Delta
    # with ||Delta|| <= 0.5 once the delay is real
    g = ilc.cases.paper_gains(3, "indirect")
    for tau in (4, 10):
        cert = ilc.certify(procs[tau], g, part="inner")
        assert not cert.certified and cert.destabilising is not None and cert.worst_rho > 1
        Delta = cert.destabilising
        assert np.linalg.norm(Delta, 2) <= 0.5 * (1 + 1e-12)
        # independent: the poles of the loop at that Delta, by python-control
        sys = g.uncertain_loop(procs[tau]).statespace(Delta)
        assert np.max(np.abs(ct.poles(sys))) > 1
    assert ilc.certify(procs[4], g, part="inner", model="delay_free").certified


def test_a_certified_law_does_not_grow_in_simulation(procs, designs):
    # Theorem 1 + Theorem 3 (corrected, radius 0.5) is certified for the causal loop at tau = 4 up to
    # a radius of about 0.6: no fixed or repeated kappa with |kappa| <= 0.5 makes its RMS grow
    cert = ilc.certify(procs[4], designs["thm3"], radius=0.5)
    assert cert.certified and cert.margin > 0 and cert.destabilising is None and cert.gamma > 0
    loop = ilc.ILCLoop(procs[4], designs["thm3"])
    for kw in (dict(uncertainty="fixed", kappa=0.5), dict(uncertainty="fixed", kappa=-0.5),
               dict(uncertainty="repeated", seed=4)):
        rms = loop.run(trials=40, disturbance="repetitive", **kw).rms
        assert rms[-1] < rms[1] and np.all(np.isfinite(rms)), kw


def test_radius_ordering(procs, designs):
    for tau in (4, 10):
        proc = procs[tau]
        bound = ilc.stabilisability_radius(proc, tol=1e-2)
        for g in (designs["inner"], ilc.cases.paper_gains(2, "indirect")):
            cert_r = ilc.certified_radius(proc, g, part="inner", tol=1e-2)
            bad_r = ilc.destabilising_radius(proc, g, part="inner", tol=1e-2)
            assert cert_r <= bad_r and cert_r <= bound * (1 + 1e-2)
            # at the certified radius: certified and no destabilising Delta (that would be a bug)
            cert = ilc.certify(proc, g, radius=cert_r, part="inner")
            assert cert.certified and cert.destabilising is None
            assert not ilc.certify(proc, g, radius=bad_r, part="inner").certified


def test_stabilisability_radius_falls_with_the_delay(procs):
    r = [ilc.stabilisability_radius(procs[tau], tol=1e-2) for tau in (0, 4, 10)]
    assert r[0] > r[1] > r[2] > 0


def test_the_search_finds_the_maximum_of_a_known_function():
    # spectral radius of [[0.5, 0], [0, 0.5]] + Delta on ||Delta|| <= 0.3 is at most 0.8, reached at 0.3 I
    val, Delta = destabilising_search(lambda D: max(abs(np.linalg.eigvals(0.5 * np.eye(2) + D))), 2, 0.3)
    assert val == pytest.approx(0.8, abs=1e-9) and np.linalg.norm(Delta, 2) <= 0.3 + 1e-12


@pytest.mark.parametrize("kwargs, exc, words", [
    (dict(radius=-1), ValueError, "radius"),
    (dict(model="sideways"), ValueError, "model: expected one of"),
    (dict(part="half"), ValueError, "part: expected one of"),
])
def test_certify_rejects_bad_input(procs, kwargs, exc, words):
    with pytest.raises(exc, match=words):
        ilc.certify(procs[4], ilc.cases.paper_gains(1, "indirect"), **kwargs)
    with pytest.raises(TypeError, match="InnerLaw or DirectLaw"):
        ilc.certify(procs[4], "gains")


def test_delay_aware_design_at_tau_0_is_the_papers(procs):
    # with no delay the delayed plant is the plant: Theorem 1 on it is the paper's design, and the
    # augmented law (K1 on the measured output) is the paper's loop (11)
    causal = ilc.design_inner_loop(procs[0], radius=0.3, structure="augmented")
    free = ilc.design_inner_loop(procs[0], radius=0.3, model="delay_free")
    assert causal.law.structure == "augmented" and free.law.structure == "predictor"
    # the predictor structure at tau = 0 reads C x_p = C xh where (11) reads the measured y: under
    # uncertainty it is another loop, certified (here) with its own level
    auto = ilc.design_inner_loop(procs[0], radius=0.3)
    assert auto.law.structure == "predictor" and auto.checks["certified on the loop that runs"]
    nat, free11 = auto.law.uncertain_loop(procs[0]), auto.law.uncertain_loop(procs[0], "delay_free")
    np.testing.assert_allclose(np.sort(np.abs(np.linalg.eigvals(nat.A_at(0.0)))),
                               np.sort(np.abs(np.linalg.eigvals(free11.A_at(0.0)))), atol=1e-6)
    assert abs(np.max(np.abs(np.linalg.eigvals(nat.A_at(0.3)))) - np.max(np.abs(np.linalg.eigvals(free11.A_at(0.3))))) > 1e-3
    for name in ("L", "K1", "K2"):
        np.testing.assert_allclose(getattr(causal.law, name), getattr(free.law, name), rtol=1e-9, atol=1e-12)
    assert causal.gamma == pytest.approx(free.gamma, rel=1e-9)
    nat = causal.law.uncertain_loop(procs[0])
    np.testing.assert_allclose(np.sort(np.abs(np.linalg.eigvals(nat.A_at(0.3)))),
                               np.sort(np.abs(np.linalg.eigvals(free.law.A_hat(procs[0], 0.3)))), atol=1e-9)


def test_delay_aware_design_runs_certified_and_converges(procs):
    # tau = 4: Theorem 1 on the delayed plant and Theorem 3 on the loop that runs, radius 0.3
    inner = ilc.design_inner_loop(procs[4], radius=0.3, structure="augmented")
    assert inner.law.L.shape == (6, 1) and inner.valid
    pd = ilc.design_indirect_ilc(procs[4], inner, disturbance="repetitive")
    assert pd.radius == 0.3 and pd.valid
    cert = ilc.certify(procs[4], pd)
    assert cert.certified and cert.radius == 0.3 and ilc.certified_radius(procs[4], pd, tol=2e-2) >= 0.3
    # the kernel runs the augmented law on the delayed plant: nominally the loop that runs is the
    # plant-time loop of the certificate, driven by the set-points the kernel used
    res = ilc.ILCLoop(procs[4], pd).run(trials=4, disturbance="repetitive")
    u = np.vstack([res.setpoints[3], 10 * np.sin(np.arange(procs[4].samples))])
    y = ct.forced_response(pd.law.uncertain_loop(procs[4], frame="plant").statespace(0.0),
                           np.arange(procs[4].samples), u).outputs
    np.testing.assert_allclose(np.ravel(y), res.outputs[3], atol=1e-9 * np.abs(res.outputs[3]).max())
    rms = ilc.ILCLoop(procs[4], pd).run(trials=30, uncertainty="fixed", kappa=0.3, disturbance="repetitive").rms
    assert np.all(np.diff(rms[1:]) < 0)
    with pytest.raises(ValueError, match="no delay-free model"):
        ilc.ILCLoop(procs[4], pd).run(trials=2, model="delay_free")


def test_default_causal_chain_at_tau_10_is_certified_and_learns(procs):
    # the user's path: Theorem 1 for the loop that runs, then Theorem 3 on it, at tau = 10. "auto"
    # takes the paper's predictor structure where the loop that runs is certified (it is at 0.2),
    # because Theorem 3 has no solution on the augmented loop there
    inner = ilc.design_inner_loop(procs[10], radius=0.2)
    assert inner.law.structure == "predictor" and inner.checks["certified on the loop that runs"]
    # the level is the loop that runs' (python-control's frequency response of its nominal d -> y
    # stays below it), far above the delay-free model's
    nominal = inner.law.uncertain_loop(procs[10]).statespace(0.0)[0, 1]
    peak = np.max(np.abs(ct.frequency_response(nominal, np.linspace(1e-4, np.pi, 4000)).complex))
    assert peak <= inner.gamma and inner.gamma > 10 * inner.measures["gamma_delay_free"]
    with pytest.raises(ilc.InfeasibleDesignError, match="Theorem 3"):
        ilc.design_indirect_ilc(procs[10], ilc.design_inner_loop(procs[10], radius=0.2, structure="augmented"),
                                disturbance="repetitive")
    law = ilc.design_indirect_ilc(procs[10], inner, disturbance="repetitive")
    cert = ilc.certify(procs[10], law)
    assert cert.certified and cert.radius == 0.2 and cert.destabilising is None and cert.worst_rho < 1
    rms = ilc.ILCLoop(procs[10], law).run(trials=40, uncertainty="repeated", seed=0).rms
    assert rms[-1] < 2e-3 * rms[0]
    with pytest.raises(ilc.InfeasibleDesignError, match="loop that runs"):
        ilc.design_inner_loop(procs[10], radius=0.35, structure="predictor")
    with pytest.raises(ValueError, match="structure"):
        ilc.design_inner_loop(procs[10], structure="smith")


def test_no_causal_design_beyond_the_bound(procs):
    with pytest.raises(ilc.InfeasibleDesignError, match="stabilisability_radius"):
        ilc.design_inner_loop(ilc.cases.injection_molding(tau=2), radius=4.0)


def test_direct_law_with_its_learning_gains_designed_on_the_loop_that_runs(procs):
    # (68)'s Ld, Kd1, then Kd2, Kd3 by Theorem 3 on the causal repetitive process: certified there
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
        free = ilc.design_direct_ilc(procs[4], disturbance="repetitive", radius=0.3, model="delay_free")
        causal = ilc.design_direct_ilc(procs[4], disturbance="repetitive", radius=0.3)
    np.testing.assert_array_equal(causal.law.Ld, free.law.Ld)
    np.testing.assert_array_equal(causal.law.Kd1, free.law.Kd1)
    assert causal.valid and "causal loop" in causal.lmi
    cert = ilc.certify(procs[4], causal)
    assert cert.certified and cert.radius == 0.3
    rms = ilc.DirectILCLoop(procs[4], causal).run(trials=25, uncertainty="fixed", kappa=0.3,
                                                  disturbance="repetitive").rms
    assert rms[-1] < rms[1]


def test_a_certificate_without_the_search_does_not_report_a_worst_rho():
    # "worst rho found 0.0000" read as a search that found a stable worst case (issue: labs that say
    # what their cells show); without the search there is no worst case to report
    proc = ilc.cases.injection_molding(tau=4)
    law = ilc.cases.paper_gains(2, "indirect")
    quick = ilc.certify(proc, law, search=False)
    assert not quick.searched and "no search for a destabilising Delta" in repr(quick) and "worst rho" not in repr(quick)
    assert quick.to_dict()["worst_rho"] is None
    full = ilc.certify(proc, law)
    assert full.searched and f"worst rho found {full.worst_rho:.4f}" in repr(full) and full.worst_rho > 1


def test_a_breakdown_of_the_lmi_along_the_trial_is_retried_in_coordinates_that_keep_its_blocks(monkeypatch):
    # the 2D LMI (30) broken down (a stand-in raising as CVXOPT's 'unknown' does): retried balanced, then
    # with each diagonal block of Xi0 in its own Lyapunov coordinates (a contraction there), the blocks
    # S = diag(S_state, S_pass) kept; broken down every time: not certified, no exception
    import ilc_control.analysis.causal_lmis as cl

    proc = ilc.cases.injection_molding(tau=4)
    law = ilc.cases.paper_gains(2, "indirect")
    from breakdowns import breaking

    real, calls = cl.trial_lmi, []
    record = lambda args: (args[0], args[3])     # Xi0, n_state

    assert ilc.certify(proc, law, model="delay_free", search=False).trial
    monkeypatch.setattr(cl, "trial_lmi", breaking(real, calls, 2, record))
    cert = ilc.certify(proc, law, model="delay_free", search=False)
    assert cert.certified and cert.trial and len(calls) == 3
    (X0, ns), (X2, _) = calls[0], calls[2]
    # the same 2D system: the state and pass blocks' spectra kept, each block now a contraction
    for sl in (slice(0, ns), slice(ns, None)):
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(X2[sl, sl])),
                                   np.sort_complex(np.linalg.eigvals(X0[sl, sl])), atol=1e-7)
        assert np.linalg.norm(X2[sl, sl], 2) < 1
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(X2)), np.sort_complex(np.linalg.eigvals(X0)),
                               atol=1e-7)
    calls.clear()
    monkeypatch.setattr(cl, "trial_lmi", breaking(real, calls, 3, record))
    broke = ilc.certify(proc, law, model="delay_free", search=False)
    assert not broke.certified and broke.trial is False and broke.inner and len(calls) == 3


def test_a_certificate_without_the_level_gives_the_same_verdict_without_its_solves(procs):
    # the adaptive switch and the range checks want the verdict only: level=False leaves out the
    # H-infinity minimisation, and nothing else
    law = ilc.design_direct_ilc(procs[4], disturbance="none", objective="nominal_rate").law
    full = ilc.certify(procs[4], law, radius=0.0, search=False)
    bare = ilc.certify(procs[4], law, radius=0.0, search=False, level=False)
    assert full.certified and bare.certified and bare.margin == full.margin and bare.gamma is None
    assert set(full.certificates) - set(bare.certificates) == {"H-infinity level"}
    # the level left out is a real one: python-control's frequency response of the loop's d -> y stays
    # below it (an upper bound certified by its LMI)
    nominal = law.uncertain_loop(procs[4]).statespace(0.0)[0, 1]
    peak = np.max(np.abs(ct.frequency_response(nominal, np.linspace(1e-4, np.pi, 4000)).complex))
    assert peak <= full.gamma
    with pytest.raises(TypeError, match="level: expected True or False, got 'no'"):
        ilc.certify(procs[4], law, level="no")
