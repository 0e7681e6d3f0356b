"""Property tests (hypothesis): random plants of order 1-6, SISO and 2 x 2, stable and unstable, tau 0-12.

Each example is a plant drawn from a seed (numpy), so a failure prints a seed that reproduces it.
The number of examples is bounded so that the suite stays well under its time budget.
"""

import dataclasses
import warnings

import control as ct
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ilc_control as ilc
from ilc_control.analysis import hinf_norm

SEEDS = st.integers(min_value=0, max_value=2 ** 32 - 1)
FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
ALLOWED = (ilc.InfeasibleDesignError, TypeError, ValueError)      # the package's own, and bad input


def random_process(seed, *, tau=None, robust=True, outputs=1):
    """A SISO plant P(z^-1) of order 1-6 with real poles in (-1.4, 1.4) (some unstable), |C B| >= 0.1,
    built by :func:`ilc.plant_from_tf` (the observable canonical realisation a user gets from a transfer
    function, errata C1), with the injection-molding uncertainty shape scaled to it.

    ``outputs=2``: a 2 x 2 plant of order 2-6, the same poles in a random basis, ``C B`` with singular
    values of at least 0.1 (learning needs it invertible), the uncertainty of rank one."""
    if outputs == 2:
        return _random_mimo(seed, tau, robust)
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    den = np.poly(rng.uniform(-1.4, 1.4, n))                  # 1 + a1 z^-1 + .. + an z^-n
    num = np.concatenate([[0.0], rng.normal(size=n)])         # b1 z^-1 + .. + bn z^-n, C B = b1
    num[1] = np.sign(num[1] or 1.0) * max(abs(num[1]), 0.1)
    plant = ilc.plant_from_tf(num, den)
    tau = int(rng.integers(0, 13)) if tau is None else tau
    unc = ilc.NormBoundedUncertainty(D=0.1 * rng.normal(size=(n, 1)), Fa=0.1 * rng.normal(size=(1, n)),
                                     Fb=0.1 * rng.normal(size=(1, 1)), radius=0.2) if robust else None
    return ilc.BatchProcess(plant=plant, Bd=rng.normal(size=(n, 1)), tau=tau, alpha=60,
                            reference=np.ones(61), uncertainty=unc, name=f"random plant, seed {seed}")


def _random_mimo(seed, tau, robust):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    T = rng.normal(size=(n, n)) + n * np.eye(n)                 # a well-conditioned random basis
    A = T @ np.diag(rng.uniform(-1.4, 1.4, n)) @ np.linalg.inv(T)
    B, C = rng.normal(size=(n, 2)), rng.normal(size=(2, n))
    U, sv, Vt = np.linalg.svd(C @ B)
    B = B + np.linalg.pinv(C) @ U @ np.diag(np.maximum(sv, 0.1) - sv) @ Vt    # lift C B's small singular values
    plant = ct.ss(A, B, C, np.zeros((2, 2)), 1)
    tau = int(rng.integers(0, 13)) if tau is None else tau
    unc = ilc.NormBoundedUncertainty(D=0.1 * rng.normal(size=(n, 1)), Fa=0.1 * rng.normal(size=(1, n)),
                                     Fb=0.1 * rng.normal(size=(1, 2)), radius=0.2) if robust else None
    return ilc.BatchProcess(plant=plant, Bd=rng.normal(size=(n, 1)), tau=tau, alpha=60,
                            reference=np.ones((2, 61)), uncertainty=unc, name=f"random 2x2 plant, seed {seed}")


OUTPUTS = pytest.mark.parametrize("outputs", [1, 2], ids=["siso", "2x2"])


@OUTPUTS
@FAST
@given(SEEDS, st.integers(min_value=0, max_value=12))
def test_delay_augmentation_is_z_to_the_minus_tau(outputs, seed, tau):
    p = random_process(seed, tau=tau, robust=False, outputs=outputs)
    w = np.linspace(0.01, 3.1, 50)
    aug = ct.frequency_response(ilc.add_input_delay(p.plant, tau), w).complex
    plain = ct.frequency_response(p.plant, w).complex
    np.testing.assert_allclose(aug, plain * np.exp(-1j * w * tau), rtol=1e-8, atol=1e-10 * np.abs(plain).max())


def _peak(sys):
    """A dense frequency sweep of python-control: a lower bound of the H-infinity norm (the largest
    singular value at each frequency)."""
    resp = ct.frequency_response(sys, np.linspace(1e-4, np.pi, 3000), squeeze=False).complex   # (p, m, w)
    return float(max(np.linalg.norm(resp[:, :, i], 2) for i in range(resp.shape[-1])))


@OUTPUTS
@SLOW
@given(SEEDS)
def test_inner_designs_hold_their_certificate_or_fail_typed(outputs, seed):
    p = random_process(seed, tau=0, outputs=outputs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
        try:
            d = ilc.design_inner_loop(p, model="delay_free")
        except ALLOWED:
            return
    assert d.certificate.holds and all(d.checks.values())
    # python-control's H-infinity norm (zero-padded to square for 2 x 2 plants, whose d -> e_r loop
    # has one input and two outputs) and a dense frequency sweep below it
    assert _peak(d.closed_loop) <= hinf_norm(d.closed_loop) * (1 + 1e-6) <= d.gamma * (1 + 2e-6)
    # an independent LMI (certify's S-procedure on the same model) agrees, and the search finds no
    # destabilising Delta inside the radius
    cert = ilc.certify(p, d.law, radius=d.radius, model="delay_free", part="inner", search=True)
    assert cert.certified and cert.destabilising is None and cert.worst_rho < 1


def _certified_in_other_coordinates(seed):
    """The 2 x 2 plant of ``seed``, its inner design and certify's verdict on it (both must hold), and the
    designed loop."""
    p = random_process(seed, tau=0, outputs=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
        d = ilc.design_inner_loop(p, model="delay_free")
        cert = ilc.certify(p, d.law, radius=d.radius, model="delay_free", part="inner", search=True)
    assert d.certificate.holds and cert.certified and cert.destabilising is None and cert.worst_rho < 1
    return d, d.law.uncertain_loop(p, "delay_free", "natural")


def _same_loop(loop, moved, rtol, atol):
    """python-control's frequency responses of the two channels (d -> y, Delta's) equal in both coordinates."""
    w = np.linspace(0.01, 3.1, 40)
    for sys_a, sys_b in ((ct.ss(loop.A, loop.Bd, loop.C, 0, True), ct.ss(moved.A, moved.Bd, moved.C, 0, True)),
                         (ct.ss(loop.A, loop.D0, loop.F, 0, True), ct.ss(moved.A, moved.D0, moved.F, 0, True))):
        np.testing.assert_allclose(ct.frequency_response(sys_b, w).complex, ct.frequency_response(sys_a, w).complex,
                                   rtol=rtol, atol=atol)


def test_a_badly_conditioned_loop_is_certified_in_balanced_coordinates():
    # found by the property test above: a 2 x 2 plant whose designed loop has cond(A) = 1.9e8; the solver
    # broke down on certify's robust-stability LMI at every radius from 0.19 (here), and certify retries a
    # breakdown in the loop's balanced coordinates, an exact similarity (powers of 2)
    from ilc_control.analysis.coordinates import balanced

    _, loop = _certified_in_other_coordinates(38404)
    b = balanced(loop)
    _same_loop(loop, b, rtol=1e-9, atol=1e-12)
    assert not np.allclose(b.A, loop.A)         # the coordinates did change


def test_a_loop_far_from_normal_is_certified_in_lyapunov_coordinates():
    # found by the property test above: a 2 x 2 plant whose designed loop has spectral radius 0.146 but
    # norm 466 (cond(A) = 2.4e10); the solver broke down at every radius, in balanced coordinates too. In
    # Lyapunov coordinates (A^T P A - P = -I, z' = R z) its A is a contraction, and certify holds
    from ilc_control.analysis.coordinates import balanced, lyapunov_coordinates

    _, loop = _certified_in_other_coordinates(5996)
    # what broke the solver, in numbers that do not depend on it (whether a solve breaks down depends on
    # the machine's floating point): far from normal, which a diagonal scaling does not mend
    assert np.linalg.cond(loop.A) > 1e10 and np.linalg.cond(balanced(loop).A) > 1e9
    m = lyapunov_coordinates(loop)
    assert np.linalg.norm(loop.A, 2) > 400 and np.linalg.norm(m.A, 2) < 1
    _same_loop(loop, m, rtol=1e-8, atol=1e-10)
    # an unstable loop has no Lyapunov coordinates: nothing to move it into
    assert lyapunov_coordinates(dataclasses.replace(loop, A=2.0 * np.eye(loop.A.shape[0]))) is None


@OUTPUTS
@SLOW
@given(SEEDS)
def test_causal_loop_equals_delay_free_model_nominally(outputs, seed):
    # the predictor compensates the delay exactly without uncertainty: the loop at plant time (set-point as
    # the plant feels it -> y) has the delay-free model's transfer function
    p = random_process(seed, outputs=outputs)
    rng = np.random.default_rng(seed + 1)
    n, q = p.n_states, outputs
    law = ilc.InnerLaw(L=0.3 * rng.normal(size=(n, q)), K1=0.5 * np.eye(q), K2=0.3 * rng.normal(size=(q, n)))
    w = np.linspace(0.01, 3.1, 40)
    causal = law.uncertain_loop(p, "causal", "plant").statespace(0.0)[:q, :q]
    free = law.uncertain_loop(p, "delay_free").statespace(0.0)[:q, :q]
    a = ct.frequency_response(causal, w).complex
    b = ct.frequency_response(free, w).complex
    assert np.all(np.isfinite(b))
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-8 * max(1.0, np.abs(b).max()))


@OUTPUTS
@SLOW
@given(SEEDS)
def test_theorem_2_designs_converge(outputs, seed):
    p = random_process(seed, tau=0, robust=False, outputs=outputs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
        try:
            inner = ilc.design_inner_loop(p, robust=False, model="delay_free")
            pd = ilc.design_indirect_ilc(p, inner, model="delay_free")
        except ALLOWED:
            return
    assert pd.analysis.stable
    rms = ilc.ILCLoop(p, pd).run(trials=60).rms
    # stable along the trial: the error of the finite trial converges (asymptotically; it may grow first)
    assert ilc.trial_convergence(p, pd).asymptotic
    assert rms[-1] < rms[0] or rms[0] == 0


@OUTPUTS
@FAST
@given(SEEDS)
def test_bad_gains_for_random_plants_are_typed(outputs, seed):
    p = random_process(seed, robust=False, outputs=outputs)
    q = outputs
    wrong = ilc.InnerLaw(L=np.ones((p.n_states + 1, q)), K1=np.eye(q), K2=np.ones((q, p.n_states + 1)))
    with pytest.raises(ilc.DimensionError, match="expected shape"):
        ilc.certify(p, wrong, radius=0)
