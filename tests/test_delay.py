"""A delay known only to a range: the law's own delay, the loop on a plant of another delay, the
certificates over a range, the delay margin and the delay estimated from data.

The reference for every loop on a mismatched plant is the runtime controller driving a plant with
its own input register (``Experiment(..., contains_delay=True)``): code that shares nothing with the
loop matrices but the law's gains.
"""

import dataclasses
import warnings

import control as ct
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.analysis import lifted_error_map
from ilc_control.laws.causal import natural_loop


@pytest.fixture(scope="module")
def proc4():
    return ilc.cases.injection_molding(tau=4)


def _errors(law, proc, d, trials=3, kind="indirect"):
    """The errors of ``trials`` trials of ``law`` on the nominal plant behind a register of ``d`` samples."""
    wide = dataclasses.replace(proc, tau_range=(min(d, proc.tau), max(d, proc.tau)))
    ex = ilc.Experiment(law, wide, ilc.add_input_delay(proc.plant, d), contains_delay=True,
                        feedback_trial0=kind == "direct")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.DivergenceWarning)
        y = np.asarray(ex.run(trials).outputs)
    return [np.asarray(proc.reference) - y[k] for k in range(trials)]


# -- the law carries its delay ------------------------------------------------------------------

def test_a_law_keeps_its_delay_through_its_dictionary():
    law = ilc.cases.paper_gains(1, "indirect").with_tau(4)
    back = ilc.law_from_dict(law.to_dict())
    assert back.tau == 4 and back == law
    assert back != law.with_tau(5)                  # another delay is another controller
    assert "tau=4" in repr(law)
    old = {k: v for k, v in law.to_dict().items() if k != "tau"}      # saved before the delay was kept
    assert ilc.law_from_dict(old).tau is None
    with pytest.raises(ValueError, match="tau"):
        law.with_tau(-1)


def test_designs_on_the_loop_that_runs_carry_their_delay(proc4):
    inner = ilc.design_inner_loop(proc4, robust=False)
    assert inner.law.tau == 4
    # the paper's route, gains of the delay-free model, take the delay of the process they run on
    assert ilc.design_inner_loop(proc4, robust=False, model="delay_free").law.tau is None


def test_the_controller_is_built_for_the_laws_delay_not_the_processs(proc4):
    law = ilc.cases.paper_gains(1, "indirect")
    proc5 = dataclasses.replace(proc4, tau=5)
    # unbound gains follow the process; bound ones keep their predictor
    assert law.controller(proc5).By.shape[1] == 1 + 5
    assert law.with_tau(4).controller(proc5).By.shape[1] == 1 + 4


# -- the loop on a plant of another delay -------------------------------------------------------

@pytest.mark.parametrize("case, kind", [(1, "indirect"), (2, "direct"), (3, "indirect")])
def test_the_general_loop_is_the_matched_one_bitwise_at_the_laws_delay(case, kind):
    for tau in (0, 4, 10):
        proc = ilc.cases.injection_molding(tau=tau)
        ctrl = ilc.cases.paper_gains(case, kind).controller(proc)
        # a register given: the general form (the one for a plant of another delay), at the law's own delay
        a, b = natural_loop(proc, ctrl), natural_loop(proc, ctrl, register=tau)
        for f in ("A", "Bw", "Bd", "C", "D0", "F", "G", "Cv", "Dv"):
            assert np.array_equal(getattr(a, f), getattr(b, f)), (tau, f)


@pytest.mark.parametrize("kind, case", [("indirect", 1), ("direct", 2)])
def test_the_lifted_map_is_the_experiment_on_a_plant_of_each_delay(proc4, kind, case):
    # e_k+1 = (I - G_d Lambda) e_k over the trial, for plant delays tau - 4 .. tau + 4: the runtime on a
    # delayed plant gives the same errors (the delay-0 and delay-8 plants included)
    law = ilc.cases.paper_gains(case, kind).with_tau(4)
    for d in range(0, 9):
        E = _errors(law, proc4, d, kind=kind)
        M = lifted_error_map(dataclasses.replace(proc4, tau=d), law, d)
        for k in range(2):
            assert np.max(np.abs(M @ E[k] - E[k + 1])) <= 1e-10 * np.max(np.abs(E[k + 1])), (d, k)


@pytest.mark.parametrize("tau", [0, 1, 4])
def test_the_map_at_one_delay_from_the_loops_powers_is_the_impulse_recursion(tau):
    # setpoint_map at one delay builds G_d from the powers of the loop's three phases; given the same delay
    # for every sample it runs the loop one impulse at a time instead (the runtime's order of the phases):
    # the two agree to rounding, on plants of a shorter, the same and a longer delay, at a Delta too
    from ilc_control.analysis.delay import setpoint_map

    proc = ilc.cases.injection_molding(tau=tau)
    wide = dataclasses.replace(proc, tau_range=(max(tau - 1, 0), tau + 2))
    for law in (ilc.cases.paper_gains(1, "indirect").with_tau(tau), ilc.cases.paper_gains(2, "direct").with_tau(tau)):
        for d in sorted({max(tau - 1, 0), tau, tau + 2}):
            for Delta in (0.0, 0.3):
                a = setpoint_map(wide, law, d, Delta)
                b = setpoint_map(wide, law, np.full(proc.samples, d), Delta)
                assert a.shape == b.shape == (proc.samples, proc.samples)
                assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), (type(law).__name__, d, Delta)
                assert np.array_equal(a == 0, b == 0)                   # the same structure of zeros


def test_a_law_whose_delay_is_neither_the_models_nor_the_plants(proc4):
    # a law built for 5 on the model of nominal delay 4, on plants of 3, 5 and 6: at d = 5 the plant and
    # the controller agree on a delay that is not the process's (this once built a wrongly sized loop)
    law = ilc.cases.paper_gains(1, "indirect").with_tau(5)
    wide = dataclasses.replace(proc4, tau_range=(3, 6))
    for d in (3, 5, 6):
        ex = ilc.Experiment(law, wide, ilc.add_input_delay(proc4.plant, d), contains_delay=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ilc.DivergenceWarning)
            y = np.asarray(ex.run(3).outputs)
        E = [np.asarray(proc4.reference) - y[k] for k in range(3)]
        M = lifted_error_map(proc4, law, d)
        for k in range(2):
            assert np.max(np.abs(M @ E[k] - E[k + 1])) <= 1e-10 * np.max(np.abs(E[k + 1])), (d, k)


def test_the_loop_within_a_trial_grows_at_its_spectral_radius_on_the_experiment(proc4):
    # trial 1 of Case 1 at d = 3 and 5: the error grows as rho^t of the mismatched loop within the trial
    law = ilc.cases.paper_gains(1, "indirect").with_tau(4)
    for d in (3, 5):
        rho = np.max(np.abs(np.linalg.eigvals(law.uncertain_loop(proc4, delay=d).A)))
        e = np.abs(_errors(law, proc4, d, trials=2)[1])
        growth = (e[200] / e[150]) ** (1 / 50)
        assert rho > 1.2 and growth == pytest.approx(rho, rel=0.02)


class ScheduledDelayPlant:
    """The nominal plant behind a register whose delay follows a schedule ``(trials, samples)``: at its
    sample ``t`` it applies the command issued at ``t - d(t)`` (``d(0)`` before the trial). Written
    for this test alone: it shares nothing with the kernels."""

    def __init__(self, proc, schedule, lead):
        self.A, self.B, self.C = (np.asarray(M, dtype=float) for M in (proc.A, proc.B, proc.C))
        self.schedule, self.lead, self.trial = np.asarray(schedule), lead, -1
        self.ninputs, self.noutputs = self.B.shape[1], self.C.shape[0]

    def reset(self):
        self.trial += 1
        self.x, self.t, self.issued = np.zeros(self.A.shape[0]), -self.lead, {}
        return self.C @ self.x

    def step(self, u):
        self.issued[self.t] = np.asarray(u, dtype=float)
        d = self.schedule[min(self.trial, len(self.schedule) - 1), max(self.t, 0)]
        v = self.issued.get(self.t - d, np.zeros(self.B.shape[1]))
        self.x = self.A @ self.x + self.B @ v
        self.t += 1
        return self.C @ self.x


def _kernel_and_experiment(proc, law, kind, delay, schedule, trials=4):
    loop = (ilc.ILCLoop(proc, law) if kind == "indirect" else ilc.DirectILCLoop(proc, law, feedback_trial0=True))
    wide = dataclasses.replace(proc, tau_range=(0, 8))
    plant = ScheduledDelayPlant(proc, schedule, law.tau)
    ex = ilc.Experiment(law, wide, plant, contains_delay=True, feedback_trial0=kind == "direct")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.DivergenceWarning)
        serial = np.asarray(loop.run(trials, delay=delay).outputs)
        block = np.asarray(loop.run(trials, delay=delay, realisations=40, threads=1).outputs)[0]
        exp = np.asarray(ex.run(trials).outputs)
    scale = np.maximum(np.max(np.abs(exp), axis=-1, keepdims=True), 1.0)
    return float(np.max(np.abs(serial - exp) / scale)), float(np.max(np.abs(block - exp) / scale))


@pytest.mark.parametrize("kind, case, learning", [("indirect", 1, {}), ("direct", 2, {}),
                                                   ("direct", 2, {"filter_pole": 0.5, "error_lead": 2})])
def test_the_kernel_runs_a_plant_of_its_own_delay_as_the_experiment_does(proc4, kind, case, learning):
    # the three forms of the issue: a constant delay, one per trial, one per trial and sample; the serial
    # and the block kernels against the runtime on a plant with its own (scheduled) register (the direct
    # law also with a learning filter and lead)
    law = dataclasses.replace(ilc.cases.paper_gains(case, kind).with_tau(4), **learning)
    T, K = proc4.samples, 4
    rng = np.random.default_rng(7)
    forms = [(d, np.full((1, T), d)) for d in (0, 2, 3, 5, 8)]
    per_trial = np.array([4, 6, 3, 5])
    forms.append((per_trial, np.repeat(per_trial[:, None], T, axis=1)))
    per_sample = rng.integers(3, 7, size=(K, T))
    forms.append((per_sample, per_sample))
    for delay, schedule in forms:
        assert max(_kernel_and_experiment(proc4, law, kind, delay, schedule, K)) <= 1e-10


def test_the_kernel_records_the_input_that_reaches_the_plant(proc4):
    # u(t - d) on a plant of delay d; the experiment records the commands through the law's register,
    # u(t - 4): the same commands shifted by d - 4 (zeros where none was issued, or the last four, which the
    # runtime issues as zeros)
    law = ilc.cases.paper_gains(1, "indirect").with_tau(4)
    T = proc4.samples
    for d in (2, 6):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ilc.DivergenceWarning)
            got = np.asarray(ilc.ILCLoop(proc4, law).run(3, delay=d).inputs)
            ex = ilc.Experiment(law, dataclasses.replace(proc4, tau_range=(2, 6)), ilc.add_input_delay(proc4.plant, d),
                                contains_delay=True)
            sent = np.asarray(ex.run(3).inputs)
        shift = d - 4
        want = np.zeros_like(sent)
        for t in range(T):
            if 0 <= t - shift < T:
                want[:, t] = sent[:, t - shift]
        scale = np.maximum(np.max(np.abs(sent), axis=-1, keepdims=True), 1.0)
        assert np.max(np.abs(got - want) / scale) <= 1e-10, d


def test_a_law_of_another_delay_runs_on_the_processs_delay(proc4):
    # the 4-step law on the delay-5 process: the kernel runs it there (as certify judges it), equal to
    # an explicit delay=5 and to the experiment on a delay-5 plant
    law = ilc.cases.paper_gains(1, "indirect").with_tau(4)
    proc5 = dataclasses.replace(proc4, tau=5, tau_range=(4, 5))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.DivergenceWarning)
        a = ilc.ILCLoop(proc5, law).run(3).rms
        b = ilc.ILCLoop(proc4, law).run(3, delay=5).rms
    assert np.array_equal(a, b) and a[2] > 1e10 * a[0]


def test_bad_delays_for_a_run(proc4):
    loop = ilc.ILCLoop(proc4, ilc.cases.paper_gains(1, "indirect").with_tau(4))
    for bad, err, words in [(-1, ValueError, "from 0"), (1.5, TypeError, "whole numbers"), ([4, 4], ValueError, "per trial"),
                            (np.zeros((3, 5), int), ValueError, "per trial and sample"), (201, ValueError, "from 0")]:
        with pytest.raises(err, match=words):
            loop.run(3, delay=bad)
    with pytest.raises(ilc.DelayMismatchError, match="delay-free"):
        loop.run(3, delay=5, model="delay_free")


def test_runtime_refuses_a_law_designed_outside_the_range(proc4):
    law = ilc.cases.paper_gains(1, "indirect").with_tau(7)
    with pytest.raises(ilc.DelayMismatchError, match="outside the delays"):
        ilc.Runtime(law, dataclasses.replace(proc4, tau_range=(3, 6)))
    with pytest.raises(ilc.DelayMismatchError, match="contains_delay=True"):
        ilc.Experiment(law.with_tau(5), dataclasses.replace(proc4, tau_range=(3, 6)), proc4.plant)


@pytest.mark.parametrize("bad, err, words", [((5, 3), ValueError, "tau_min <= tau"), ((1, 2), ValueError, "contain tau"),
                                             ((3,), TypeError, "pair"), ("36", TypeError, "pair"),
                                             ((3, 400), ValueError, "longer than the trial")])
def test_bad_delay_ranges(proc4, bad, err, words):
    with pytest.raises(err, match=words):
        dataclasses.replace(proc4, tau_range=bad)


def test_bad_delay_variation(proc4):
    with pytest.raises(ValueError, match="delay_varies.*'constant'"):
        dataclasses.replace(proc4, delay_varies="often")
    rng = dataclasses.replace(proc4, tau_range=(3, 6), delay_varies="trial")
    assert rng.delays == (3, 4, 5, 6) and "in [3, 6] (trial)" in repr(rng)


# -- certificates over the range ----------------------------------------------------------------

def test_the_paper_laws_are_certified_at_their_delay_and_not_over_the_range(proc4):
    rng = dataclasses.replace(proc4, tau_range=(3, 6))
    for case, kind in [(1, "indirect"), (1, "direct")]:
        law = ilc.cases.paper_gains(case, kind).with_tau(4)
        assert ilc.certify(proc4, law, radius=0).certified
        cert = ilc.certify(rng, law, radius=0)
        assert not cert.certified and cert.law_tau == 4
        assert cert.delays[4].certified and not any(cert.delays[d].certified for d in (3, 5, 6))
        assert cert.witness_delay in (3, 5) and cert.worst_rho > 1


def test_a_delay_changing_between_trials_is_judged_on_the_pd_laws_profile(proc4):
    # the PD law's error has no recursion of its own when the plant's delay changes between trials
    # (e_k+1 = (I - G_k+1 Lambda) e_k + (G_k - G_k+1) v_k): the common norm is the learnt profile's,
    # v_k+1 = (I - Lambda G_k) v_k + const, on the samples some delay of the range reaches
    from ilc_control.analysis.delay import profile_samples, reachable_norm, setpoint_map, update_matrix

    base = ilc.cases.paper_gains(1, "indirect")
    law = dataclasses.replace(base, K1=0.5 * base.K1, K2=0.5 * base.K2, L=0.5 * base.L, K3=[[0.3]], K4=[[0.0]],
                              tau=4)
    rng = dataclasses.replace(proc4, tau_range=(3, 4), delay_varies="trial")
    R = profile_samples(rng, law)
    G3, G4 = setpoint_map(rng, law, 3), setpoint_map(rng, law, 4)
    assert R.tolist() == np.flatnonzero(np.any(G3 != 0, axis=0) | np.any(G4 != 0, axis=0)).tolist()
    # the last sample of the set-point reaches an output on the plant of delay 3 and none on delay 4's: the
    # update integrates the error into it during the delay-4 trials, a unit vector of their map
    last = proc4.samples - 1
    assert last in R and not np.any(G4[:, last])
    Lam = update_matrix(law, proc4.samples, 1)
    M4 = np.eye(R.size) - Lam[R] @ G4[:, R]
    unit = (R == last).astype(float)
    np.testing.assert_array_equal(M4 @ unit, unit)
    assert reachable_norm(rng, law, 4) == pytest.approx(np.linalg.norm(M4, 2), rel=1e-12)
    assert np.linalg.norm(M4, 2) >= 1
    assert reachable_norm(rng, law, 3) == pytest.approx(np.linalg.norm(np.eye(R.size) - Lam[R] @ G3[:, R], 2),
                                                       rel=1e-12)
    # a law with a learning filter: the whole profile's map (ilc.analysis.learning_map), as before
    filtered = dataclasses.replace(law, filter_pole=0.5)
    assert reachable_norm(rng, filtered, 4) == pytest.approx(
        np.linalg.norm(ilc.analysis.learning_map(rng, filtered, 4), 2), rel=1e-12)


def test_a_radius_below_one_is_a_certificate_only_when_a_quadratic_function_confirms_it():
    from ilc_control.analysis.delay import CONTRACTION_TOL, confirmed_radius

    # a contraction in the 2-norm: P = I
    assert confirmed_radius(np.diag([0.5, -0.4])) == (pytest.approx(0.5, abs=1e-15), "P = I")
    # rho 0.5 (triangular), norm above 10: not P = I, but its own Lyapunov function
    M = np.array([[0.5, 10.0], [0.0, 0.5]])
    rho, how = confirmed_radius(M)
    assert rho == pytest.approx(0.5, abs=1e-12) and how == "its Lyapunov function"
    assert np.linalg.norm(M, 2) > 10
    # a Jordan block of 0.3 with a large coupling, rotated so that its eigenvalues are no longer read off a
    # triangle: its true radius is 0.3 < 1 and the computed one below 1 too (0.3 plus about
    # (1e-15 * 10^9)^(1/10) = 0.25), but its Lyapunov function (sum_k M'^k M^k, of norm about 1.5e20 by
    # scipy, ||M^k|| up to 6e9) cannot be checked in double precision: no certificate
    n = 10
    J = 0.3 * np.eye(n) + 10.0 * np.eye(n, k=1)
    U, _ = np.linalg.qr(np.random.default_rng(0).standard_normal((n, n)))
    rho, how = confirmed_radius(U @ J @ U.T)
    assert 0.3 - 1e-3 < rho < 1 and how is None
    # the same block with a weak coupling is confirmed
    assert confirmed_radius(U @ (0.3 * np.eye(n) + 0.1 * np.eye(n, k=1)) @ U.T)[1] is not None
    assert CONTRACTION_TOL == 1e-9


def test_certify_does_not_take_an_unconfirmed_radius_for_a_certificate(proc4, monkeypatch):
    # a law learning on a plant of its own delay through the lifted map: the range law's structure
    law = dataclasses.replace(ilc.cases.paper_gains(1, "indirect").with_tau(4), filter_pole=0.5)
    wide = dataclasses.replace(proc4, tau_range=(4, 5))
    ok = ilc.certify(wide, law, radius=0)
    assert ok.delays[4].certified and "confirmed by P = I" in ok.delays[4].how
    from ilc_control.analysis import certificates
    from ilc_control.analysis.delay import lifted_contraction

    # the radius as computed, its confirmation withheld: the verdict is no certificate, no witness either
    monkeypatch.setattr(certificates, "lifted_contraction",
                        lambda *a, **k: (lifted_contraction(*a, **k)[0], None))
    cert = ilc.certify(wide, law, radius=0)
    assert not cert.delays[4].certified and cert.delays[4].trial is False and cert.delays[4].witness is None
    assert "confirmed" not in cert.delays[4].how and "confirms it in double precision" in cert.delays[4].reason


def test_certify_judges_the_deployed_predictor_not_a_rebuilt_one(proc4):
    # before: certify(injection_molding(tau=5), law_designed_at_4) rebuilt a 5-step predictor
    law = ilc.cases.paper_gains(1, "indirect")
    proc5 = ilc.cases.injection_molding(tau=5)
    assert ilc.certify(proc5, law, radius=0).certified               # gains used with a 5-step predictor
    cert = ilc.certify(proc5, law.with_tau(4), radius=0)             # the 4-step one, deployed
    assert not cert.certified and set(cert.delays) == {5}
    # the witness is the nominal plant: its loop within the trial is unstable (the Experiment's growth)
    assert cert.delays[5].witness is not None and not cert.delays[5].inner


def test_delay_margin_of_the_paper_law(proc4):
    m = ilc.delay_margin(proc4, ilc.cases.paper_gains(1, "indirect").with_tau(4), radius=0)
    assert m.interval == (4, 4) and m.below.delay == 3 and m.above.delay == 5
    assert m.below.witness is not None and m.above.witness is not None


def test_delay_margin_refuses_bad_arguments_before_any_certificate(proc4, monkeypatch):
    import ilc_control.analysis.margin as margin

    def no_certificate(*args, **kwargs):
        raise AssertionError("a certificate was computed before the arguments were checked")

    monkeypatch.setattr(margin, "certify", no_certificate)
    law = ilc.cases.paper_gains(1, "indirect").with_tau(4)
    with pytest.raises(ValueError, match="varies: expected one of 'constant', 'trial', 'sample', got 'often'"):
        ilc.delay_margin(proc4, law, varies="often")
    with pytest.raises(TypeError, match="law: expected InnerLaw or DirectLaw .* got str"):
        ilc.delay_margin(proc4, "the paper's law")
    with pytest.raises(ValueError, match="limit: expected an integer >= 0, got -1"):
        ilc.delay_margin(proc4, law, limit=-1)


def test_a_delay_changing_within_a_trial(proc4):
    # one Lyapunov function common to the loops of every delay (one register of max(tau_max, tau) commands)
    rng = dataclasses.replace(proc4, tau_range=(3, 5), delay_varies="sample")
    direct = ilc.cases.paper_gains(2, "direct").with_tau(4)
    cert = ilc.certify(rng, direct, radius=0, part="inner")
    assert cert.certified and cert.certificates["switched robust stability"].holds
    # along the trial nothing is certified for a delay that moves within it; a sequence drawn, repeated on
    # every trial, makes this law's learning diverge: the witness, judged by the kernel below
    full = ilc.certify(rng, direct, radius=0)
    seq_w = np.asarray(full.witness_sequence)
    assert not full.certified and full.inner and "diverge" in full.delays[4].reason
    assert seq_w.shape == (proc4.samples,) and set(seq_w.tolist()) <= {3, 4, 5}
    indirect = ilc.certify(rng, ilc.cases.paper_gains(1, "indirect").with_tau(4), radius=0, part="inner")
    assert not indirect.certified and indirect.witness_delay == 3 and "[3]" in indirect.delays[3].reason
    # the kernel on random delay sequences in 3..5 agrees: the certified loop stays as bounded as at its
    # own delay, the other grows as its witness says
    seq = np.random.default_rng(5).integers(3, 6, size=(1, proc4.samples))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.DivergenceWarning)
        d_own = ilc.DirectILCLoop(proc4, direct, feedback_trial0=True).run(1, disturbance="repetitive").rms[0]
        d_seq = ilc.DirectILCLoop(proc4, direct, feedback_trial0=True).run(1, disturbance="repetitive",
                                                                          delay=seq).rms[0]
        i_seq = ilc.ILCLoop(proc4, ilc.cases.paper_gains(1, "indirect").with_tau(4)).run(
            1, disturbance="repetitive", delay=seq).rms[0]
    assert d_seq < 3 * d_own and i_seq > 1e6
    # the witness on the kernel: the learnt map of that sequence (built sample by sample) is the kernel's,
    # and the error grows from trial to trial as its spectral radius says
    from ilc_control.analysis.delay import setpoint_map, update_matrix

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.DivergenceWarning)
        rms = ilc.DirectILCLoop(rng, direct, feedback_trial0=True).run(120, delay=np.tile(seq_w, (120, 1))).rms
    G = setpoint_map(rng, direct, seq_w)
    Lam = update_matrix(direct, proc4.samples, 1)
    reach = np.flatnonzero(np.any(G != 0, axis=1))
    rho = np.max(np.abs(np.linalg.eigvals(np.eye(reach.size) - G[reach] @ Lam[:, reach])))
    # it learns at first (1.8 after 10 trials, from 248), then the mode of radius rho takes over
    assert rho > 1.05 and rms[10] < 0.05 * rms[0] and rms[119] > 1e10 * rms[10]
    assert (rms[119] / rms[79]) ** (1 / 40) == pytest.approx(rho, rel=0.05)     # measured 1.463 against 1.411


# -- the delay from data ------------------------------------------------------------------------

def test_estimate_delay_is_exact_with_one_percent_noise(proc4):
    # the target: every delay 0..12 from one trial, white noise of 1 % of the output's peak,
    # the interval holding the truth at 5 % (three input draws)
    for seed in range(3):
        u = np.random.default_rng(seed).standard_normal(proc4.samples)
        for d in range(13):
            y = ct.forced_response(ilc.add_input_delay(proc4.plant, d), U=u).outputs
            y = y + 0.01 * np.max(np.abs(y)) * np.random.default_rng(100 + seed).standard_normal(y.size)
            est = ilc.estimate_delay(u, y, proc4)
            assert est.delay == d and est.interval[0] <= d <= est.interval[1], (seed, d, est)


def test_estimate_delay_from_two_trials_cancels_a_repetitive_disturbance(proc4):
    rng = np.random.default_rng(3)
    d = 6
    dist = 10 * np.sin(np.arange(proc4.samples))
    runs = []
    for _ in range(2):
        u = rng.standard_normal(proc4.samples)
        # the disturbance enters undelayed: give the delayed system a register on u only
        y_u = ct.forced_response(ilc.add_input_delay(proc4.plant, d), U=u).outputs
        y_d = ct.forced_response(ct.ss(proc4.A, proc4.Bd, proc4.C, 0, 1), U=dist).outputs
        runs.append((u, y_u + y_d))
    (u1, y1), (u0, y0) = runs
    alone = ilc.estimate_delay(u1, y1, proc4)
    both = ilc.estimate_delay(u1, y1, proc4, baseline=(u0, y0))
    assert both.delay == d and both.interval == (d, d)
    assert alone.interval[1] - alone.interval[0] >= both.interval[1] - both.interval[0]


def test_estimate_delay_refuses_what_it_cannot_tell(proc4):
    z = np.zeros(proc4.samples)
    with pytest.raises(ilc.InsufficientDataError, match="does not excite"):
        ilc.estimate_delay(z, z, proc4)
    with pytest.raises(ilc.InsufficientDataError, match="too few"):
        ilc.estimate_delay(np.ones(12), np.ones(12), proc4)
    with pytest.raises(ilc.DimensionError, match="201 samples"):
        ilc.estimate_delay(np.ones(201), np.ones(200), proc4)
    with pytest.raises(ValueError, match="finite"):
        ilc.estimate_delay(np.full(201, np.nan), np.ones(201), proc4)
    with pytest.raises(ValueError, match="level"):
        ilc.estimate_delay(np.ones(201), np.ones(201), proc4, level=0.2)
    # a baseline that is not a pair is named by its kind and length, not printed in full
    with pytest.raises(TypeError, match=r"expected a pair \(u0, y0\) of another trial's records, got a tuple of 1$"):
        ilc.estimate_delay(np.ones(201), np.ones(201), proc4, baseline=(np.ones(201),))


def test_heavy_noise_widens_the_interval_rather_than_lying(proc4):
    u = np.random.default_rng(1).standard_normal(proc4.samples)
    y = ct.forced_response(ilc.add_input_delay(proc4.plant, 5), U=u).outputs
    y = y + 0.5 * np.max(np.abs(y)) * np.random.default_rng(2).standard_normal(y.size)
    est = ilc.estimate_delay(u, y, proc4)
    assert est.interval[0] <= 5 <= est.interval[1] and est.interval[1] > est.interval[0]


def test_a_breakdown_of_the_switched_lmi_is_retried_and_never_said_as_no_solution(proc4, monkeypatch):
    # the switched LMI broken down (a stand-in raising as CVXOPT's 'unknown' does): retried in balanced,
    # then Lyapunov coordinates, one change for every loop (one Lyapunov matrix for all); broken down
    # every time, the verdict says so, and does not say the LMI has no solution
    import ilc_control.analysis.certificates as certs

    rng = dataclasses.replace(proc4, tau_range=(3, 5), delay_varies="sample")
    direct = ilc.cases.paper_gains(2, "direct").with_tau(4)
    from breakdowns import breaking

    real, calls = certs.switched_stability_lmi, []
    monkeypatch.setattr(certs, "switched_stability_lmi", breaking(real, calls, 2))
    cert = ilc.certify(rng, direct, radius=0, part="inner")
    assert cert.certified and len(calls) == 3
    # the loops moved together: the first loop's Lyapunov factor R for all, so that one Lyapunov matrix
    # still serves every delay
    from ilc_control.analysis.coordinates import _lyapunov_factor

    R = _lyapunov_factor(calls[0][0].A)
    for before, after in zip(calls[0], calls[2]):
        np.testing.assert_allclose(after.A, R @ before.A @ np.linalg.inv(R), atol=1e-9 * np.abs(after.A).max())
    calls.clear()
    monkeypatch.setattr(certs, "switched_stability_lmi", breaking(real, calls, 3))
    broke = ilc.certify(rng, direct, radius=0, part="inner")
    reason = broke.delays[4].reason
    assert not broke.certified and "broke down" in reason and "has no solution" not in reason
