"""Repetitive-process form (28)/(63) and stability along the trial."""

import control as ct
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.analysis import analyse_xi, lyapunov_test


@pytest.fixture(scope="module")
def proc():
    return ilc.cases.injection_molding()


def test_errata_a5_counterexample():
    # Xi = [[0.9, 1], [-0.2, 0.5]]: rho(Xi) = sqrt(0.65) < 1 but G(1) = -0.2 / 0.1 + 0.5 = -1.5
    Xi = np.array([[0.9, 1.0], [-0.2, 0.5]])
    assert np.max(np.abs(np.linalg.eigvals(Xi))) == pytest.approx(np.sqrt(0.65))
    pt = analyse_xi(Xi[:1, :1], Xi[:1, 1:], Xi[1:, :1], Xi[1:, 1:])
    assert pt.gain_at_dc == pytest.approx(1.5, rel=1e-12)
    assert pt.max_rho_G == pytest.approx(1.5, rel=1e-12) and not pt.stable
    assert lyapunov_test(Xi, 1, block_diagonal=False)[0]        # a full S only proves rho(Xi) < 1
    assert not lyapunov_test(Xi, 1, block_diagonal=True)[0]     # (30) with S = diag(S1, S2)


def test_a_stable_process_passes_every_test():
    Xi = np.array([[0.5, 0.3], [0.2, 0.4]])
    pt = analyse_xi(Xi[:1, :1], Xi[:1, 1:], Xi[1:, :1], Xi[1:, 1:])
    assert pt.stable
    assert lyapunov_test(Xi, 1)[0]


@pytest.mark.parametrize("law", ["indirect", "direct"])
def test_frequency_measure_agrees_with_python_control(proc, law):
    rp = ilc.repetitive_form(proc, ilc.cases.paper_gains(1, law))
    pt = analyse_xi(rp.A, rp.B, rp.C, rp.D)
    w = np.linspace(0, np.pi, 2048)
    mag = ct.frequency_response(ct.ss(rp.A, rp.B, rp.C, rp.D, 1), w).magnitude
    assert pt.max_gain_G == pytest.approx(np.max(mag), rel=1e-9)
    assert pt.state_radius == pytest.approx(np.max(np.abs(ct.ss(rp.A, rp.B, rp.C, rp.D, 1).poles())), rel=1e-9)


@pytest.mark.parametrize("law, kappa", [("indirect", 0.0), ("indirect", 0.3), ("direct", -0.4), ("direct", 0.5)])
def test_repetitive_form_predicts_the_next_trial_of_the_kernel(proc, law, kappa):
    # (28)/(63) are exact for a Delta repeated on every trial: driving the repetitive process
    # with trial k's error gives trial k+1's error of the (delay-free) loop simulation.
    g = ilc.cases.paper_gains(2, law)
    Loop = ilc.ILCLoop if law == "indirect" else ilc.DirectILCLoop
    res = Loop(proc, g).run(trials=4, uncertainty="fixed", kappa=kappa, model="delay_free")
    rp = ilc.repetitive_form(proc, g, kappa)
    sys = ct.ss(rp.A, rp.B, rp.C, rp.D, 1)
    for k in (1, 2):
        pred = ct.forced_response(sys, np.arange(proc.samples), res.errors[k]).outputs
        np.testing.assert_allclose(pred, res.errors[k + 1], atol=1e-9 * np.abs(res.errors[k + 1]).max())


def test_papers_gains_as_they_are(proc):
    # Reported, not tuned: nominally all six published designs are stable along the trial; over the
    # uncertainty set of Section 5 (kappa in [-0.5, 0.5]) the direct designs of Cases 2 and 3 are not.
    verdict = {}
    for case in (1, 2, 3):
        for law in ("indirect", "direct"):
            rep = ilc.stability_along_trial(proc, ilc.cases.paper_gains(case, law), lyapunov=False)
            assert rep.nominal.stable
            verdict[(case, law)] = rep.stable
    assert verdict == {(1, "indirect"): True, (1, "direct"): True, (2, "indirect"): True,
                       (2, "direct"): False, (3, "indirect"): True, (3, "direct"): False}
    rep = ilc.stability_along_trial(proc, ilc.cases.paper_gains(2, "direct"))
    assert rep.worst.kappa == 0.5 and rep.worst.max_rho_G > 3 and not rep.lyapunov_vertices[0]


def test_instability_along_the_trial_shows_in_simulation(proc):
    # Case 2 direct at kappa = +0.5: max |G| = 3.02, so the error grows for many trials before the
    # finite trial length (rho(D) < 1) brings it down again.
    res = ilc.DirectILCLoop(proc, ilc.cases.paper_gains(2, "direct")).run(
        trials=12, uncertainty="fixed", kappa=0.5, model="delay_free")
    assert res.rms[10] > 1000 * res.rms[0]
    # the lifted view agrees: convergent over 200 samples (|D| < 1), but not monotone (norm > 1)
    rho, norm = ilc.finite_trial_convergence(proc, ilc.cases.paper_gains(2, "direct"), 0.5)
    assert rho < 1 < norm
    ok = ilc.DirectILCLoop(proc, ilc.cases.paper_gains(2, "direct")).run(
        trials=12, uncertainty="fixed", kappa=0.3, model="delay_free")
    assert ilc.stability_along_trial(proc, ilc.cases.paper_gains(2, "direct"), radius=0.3,
                                     lyapunov=False).stable
    assert np.all(np.diff(ok.rms) < 0)


def test_bad_input(proc):
    with pytest.raises(TypeError, match="IndirectLaw or DirectLaw"):
        ilc.repetitive_form(proc, "gains")
    with pytest.raises(ValueError, match="radius"):
        ilc.stability_along_trial(proc, ilc.cases.paper_gains(1, "direct"), radius=-1)
    with pytest.raises(ilc.DimensionError):
        lyapunov_test([np.eye(2), np.eye(3)], 1)
    with pytest.raises(ValueError, match="n_state"):
        lyapunov_test(np.eye(2), 2)


@pytest.mark.parametrize("law", ["indirect", "direct"])
def test_lifted_map_is_the_simulated_trial_to_trial_map(proc, law):
    from ilc_control import finite_trial_convergence, lifted_map
    g = ilc.cases.paper_gains(2, law)
    Loop = ilc.ILCLoop if law == "indirect" else ilc.DirectILCLoop
    res = Loop(proc, g).run(trials=3, uncertainty="fixed", kappa=0.2, model="delay_free")
    G = lifted_map(proc, g, 0.2)
    np.testing.assert_allclose(G @ res.errors[1], res.errors[2], atol=1e-9 * np.abs(res.errors[2]).max())
    rho, norm = finite_trial_convergence(proc, g, 0.2)
    assert rho == pytest.approx(abs(ilc.repetitive_form(proc, g, 0.2).D[0, 0]))
    # a finite section of the Toeplitz operator is bounded by the frequency-response peak
    pt = ilc.stability_along_trial(proc, g, radius=0, lyapunov=False).nominal
    G0 = lifted_map(proc, g)
    assert np.linalg.norm(G0, 2) <= pt.max_gain_G * (1 + 1e-9)


def test_convergence_is_said_honestly(proc):
    # Case 2 direct at kappa = +0.5: convergent over the finite trial (|D| < 1) but not monotone, and the
    # error grows by orders of magnitude first; the bound on that growth holds for the simulated trials
    g = ilc.cases.paper_gains(2, "direct")
    c = ilc.trial_convergence(proc, g, kappa=0.5, trials=20)
    assert c.asymptotic and not c.monotone and c.peak_growth > 1e4 and c.verdict.startswith("converges, after")
    res = ilc.DirectILCLoop(proc, g).run(trials=16, uncertainty="fixed", kappa=0.5, model="delay_free")
    e = res.errors
    growth = max(np.linalg.norm(e[k]) / np.linalg.norm(e[1]) for k in range(2, 16))
    assert growth > 1e3 and growth <= c.peak_growth * (1 + 1e-9)
    assert ilc.trial_convergence(proc, ilc.cases.paper_gains(1, "indirect")).verdict == "converges monotonically"


@pytest.mark.parametrize("shape", [(300, 2, 2), (300, 1, 3), (300, 3, 1), (300, 3, 3), (4, 50, 2, 4)])
def test_stacked_spectral_norms_and_solves_are_numpys(shape):
    # the closed forms that make MIMO analysis fast, against numpy's SVD and LAPACK solve
    from ilc_control.analysis.stability import _norm2, _solve
    rng = np.random.default_rng(sum(shape))
    M = rng.normal(size=shape) + 1j * rng.normal(size=shape)
    np.testing.assert_allclose(_norm2(M), np.linalg.norm(M, 2, axis=(-2, -1)), rtol=1e-12)
    k = shape[-1]
    S = rng.normal(size=shape[:-2] + (k, k)) + 1j * rng.normal(size=shape[:-2] + (k, k))
    H = rng.normal(size=(1,) * (len(shape) - 2) + (k, 2)) + 0j
    expected = np.linalg.solve(S, np.broadcast_to(H, S.shape[:-2] + H.shape[-2:]))
    np.testing.assert_allclose(_solve(S, H), expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
