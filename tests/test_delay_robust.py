"""Along the trial with a delay error and Delta together: the lifted small-gain certificate.

Judged apart from the test itself: the lifted uncertainty channels against the set-point map built
sample by sample (constant Delta) and against the loop propagated with a Delta that changes at every
sample, written out here; a certified verdict against the spectral radius and the norm of the map at
random Delta sequences of the ball, and against the kernel run with kappa(t) drawn per sample."""

import dataclasses
import warnings

import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.analysis import lifted_small_gain
from ilc_control.analysis.delay import filter_matrix, phase_loops, setpoint_map, update_matrix
from ilc_control.analysis.delay_robust import lifted_uncertainty


def _filtered(K3=0.6):
    base = ilc.cases.paper_gains(1, "indirect")
    return dataclasses.replace(base, K1=0.3 * base.K1, K2=0.3 * base.K2, L=0.5 * base.L, K3=[[K3]], K4=[[0.1]],
                               tau=5, filter_pole=0.5, error_lead=2)


@pytest.fixture(scope="module")
def proc():
    return dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6))


def _propagated(proc, law, d, deltas):
    """G at a Delta that changes every sample: the loop's phases stepped with their own A_at(Delta(s)) and
    the loop's Bw_at(Delta(s)) (as setpoint_map at a constant Delta), one impulse of the set-point at a time."""
    loop, early, late, tau_c = phase_loops(proc, law, d)
    T, p = proc.samples, proc.n_outputs
    G = np.zeros((T * p, T))
    for j in range(T):
        z = np.zeros(loop.A.shape[0])
        for i, s in enumerate(range(-tau_c, T)):
            ph = early if s < 0 else late if s >= T - tau_c else loop
            if s >= 0:
                G[s * p:(s + 1) * p, j] = loop.C @ z
            w = np.array([1.0 if s + tau_c == j else 0.0])
            z = ph.A_at(deltas[i]) @ z + loop.Bw_at(deltas[i]) @ w
    return G


def test_the_lifted_channels_are_the_loop_at_a_constant_and_a_moving_delta(proc):
    law = _filtered()
    for d in (3, 4, 6):
        lifted = lifted_uncertainty(proc, law, d)
        S, q = lifted.Hqp.shape[0] // lifted.nq, lifted.nq
        for kappa in (0.0, 0.3, -0.5):
            ref = setpoint_map(proc, law, d, kappa)
            np.testing.assert_allclose(lifted.at(np.tile(kappa * np.eye(q), (S, 1, 1))), ref,
                                       atol=1e-12 * np.abs(ref).max())
    deltas = np.random.default_rng(3).uniform(-0.4, 0.4, size=(S, q, q))
    ref = _propagated(proc, law, 6, deltas)
    np.testing.assert_allclose(lifted.at(deltas), ref, atol=1e-12 * np.abs(ref).max())
    # the channel from Delta back to itself is causal: strictly lower block-triangular
    assert np.all(np.triu(lifted.Hqp) == 0)


def test_a_certified_law_contracts_for_every_delta_sequence_drawn(proc):
    law, r = _filtered(), 0.1
    Q, Lam = filter_matrix(law, proc.samples, 1), update_matrix(law, proc.samples, 1)
    rng = np.random.default_rng(0)
    for d in (3, 4, 5, 6):
        verdict = lifted_small_gain(proc, law, d, r)
        assert verdict.certified and verdict.weight == "identity" and verdict.margin > 0, d
        lifted = lifted_uncertainty(proc, law, d)
        S, q = lifted.Hqp.shape[0] // lifted.nq, lifted.nq
        for _ in range(10):
            raw = rng.normal(size=(S, q, q))
            deltas = r * raw / np.linalg.norm(raw, 2, axis=(1, 2))[:, None, None]      # on the sphere
            M = Q @ (np.eye(proc.samples) - Lam @ lifted.at(deltas))
            assert np.linalg.norm(M, 2) < 1 and np.max(np.abs(np.linalg.eigvals(M))) < 1, d


def test_certify_over_the_range_at_a_radius_and_the_kernel_agrees(proc):
    law = ilc.design_over_delays(proc, ilc.cases.paper_gains(1, "indirect")).law
    cert = ilc.certify(proc, law, radius=0.1, search=False)
    assert cert.certified and all("small-gain" in v.how for v in cert.delays.values())
    trial = ilc.certify(dataclasses.replace(proc, delay_varies="trial"), law, radius=0.1, search=False)
    assert trial.certified                      # one norm (P = I) for every delay of the range
    # the kernel, kappa(t) drawn per sample and repeated on every trial, the plant's own delay
    at = dataclasses.replace(proc, uncertainty=dataclasses.replace(proc.uncertainty, radius=0.1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.DivergenceWarning)
        for d in (3, 6):
            rms = ilc.ILCLoop(at, law).run(60, delay=d, uncertainty="repeated", realisations=8, seed=1,
                                           keep="rms").rms
            assert np.all(rms[:, 1:].max(axis=1) <= rms[:, 0]) and np.all(rms[:, -1] < 0.05 * rms[:, 0]), d


def test_where_the_test_fails_the_verdict_says_why_or_shows_a_witness(proc):
    one = ilc.cases.injection_molding(tau=4)
    # the test alone is not enough at 0.15, and no constant Delta is found that breaks the learning (or,
    # without the search, none was looked for: the reason says which)
    cert = ilc.certify(one, _filtered(), radius=0.15)
    v = cert.delays[4]
    assert not cert.certified and v.inner and v.witness is None and "small-gain test fails" in v.reason
    assert "was found" in v.reason
    unsearched = ilc.certify(one, _filtered(), radius=0.15, search=False).delays[4]
    assert unsearched.witness is None and "no search" in unsearched.reason
    # a faster learning gain: certified by nothing at 0.2, and a constant Delta the learning diverges on
    fast = _filtered(K3=1.4)
    cert = ilc.certify(one, fast, radius=0.2)
    v = cert.delays[4]
    assert not cert.certified and v.inner and v.trial is False and v.witness is not None
    assert np.linalg.norm(v.witness, 2) <= 0.2 * (1 + 1e-9)
    assert ilc.analysis.lifted_radius(one, fast, 4, v.witness) >= 1 > ilc.analysis.lifted_radius(one, fast, 4)


def test_bad_arguments_are_refused(proc):
    with pytest.raises(ValueError, match="'identity' or 'lyapunov'"):
        lifted_small_gain(proc, _filtered(), 4, 0.1, weights=("diagonal",))
    with pytest.raises(ValueError, match="non-empty tuple"):
        lifted_small_gain(proc, _filtered(), 4, 0.1, weights=())
    with pytest.raises(ValueError, match="radius"):
        lifted_small_gain(proc, _filtered(), 4, -0.1)
    with pytest.raises(ValueError, match="delay"):
        lifted_small_gain(proc, _filtered(), -1, 0.1)
    with pytest.raises(TypeError, match="IndirectLaw or DirectLaw"):
        lifted_small_gain(proc, "the paper's law", 4, 0.1)
    with pytest.raises(TypeError, match="switching: expected True or False"):
        lifted_small_gain(proc, _filtered(), 4, 0.1, switching="yes")


def test_a_delay_changing_between_trials_at_a_radius(proc):
    # the filtered law's state is its profile already: the switching test is the P = I one
    law = _filtered()
    a = lifted_small_gain(proc, law, 3, 0.05, switching=True)
    b = lifted_small_gain(proc, law, 3, 0.05, weights=("identity",))
    assert a.certified and (a.weight, a.margin) == (b.weight, b.margin)
    # the PD law's is its learnt profile on the samples some delay reaches: at delay 4 of 3..4 the last
    # set-point sample reaches no output (a unit vector of the map), so no multiplier makes the test hold
    base = ilc.cases.paper_gains(1, "indirect")
    pd = dataclasses.replace(base, K1=0.5 * base.K1, K2=0.5 * base.K2, L=0.5 * base.L, K3=[[0.3]], K4=[[0.0]],
                             tau=4)
    two = dataclasses.replace(proc, tau_range=(3, 4), delay_varies="trial")
    v = lifted_small_gain(two, pd, 4, 0.01, switching=True)
    assert not v.certified and v.margin <= 0 and v.weight == "identity"
