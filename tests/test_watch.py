"""The experiment watching its plant's delay within the trial: it names a plant one sample (or more)
off the law's delay before the error explodes, stops safely when asked, and stays silent on a plant of
the law's own delay under uncertainty and noise.

The true delays are those of the plants built here (``ilc.add_input_delay`` of the model); the growth
they cause is the one issue measurements and test_delay.py establish (RMS of trial 1 past 1e9).
"""

import dataclasses
import warnings

import control as ct
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.laws.causal import uncertainty_of


@pytest.fixture(scope="module")
def proc():
    return dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(2, 8))


@pytest.fixture(scope="module")
def law():
    return ilc.cases.paper_gains(1, "indirect").with_tau(4)


class Recorder:
    """A plant (reset/step) that keeps every command it receives."""

    def __init__(self, sys):
        self.sys, self.sent = sys, []

    def fingerprint(self):
        return "recorder"

    def reset(self):
        self.x = np.zeros(self.sys.nstates)
        return self.sys.C @ self.x

    def step(self, u):
        u = np.asarray(u, dtype=float).reshape(-1)
        self.sent.append(u.copy())
        self.x = self.sys.A @ self.x + self.sys.B @ u
        return self.sys.C @ self.x


@pytest.mark.parametrize("d", [2, 3, 5, 6, 8])
def test_a_plant_off_the_laws_delay_is_named_within_the_first_trial_with_commands(proc, law, d):
    ex = ilc.Experiment(law, proc, ilc.add_input_delay(proc.plant, d), contains_delay=True, watch_delay="warn")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = ex.run(2)
    flags = [w for w in caught if issubclass(w.category, ilc.ModelWarning)]
    assert flags and f"looks like {d} samples" in str(flags[0].message)
    first = ex.flags[0]
    assert first["trial"] == 1 and first["delay"] == d and first["interval"] == [d, d] and first["t"] <= 24
    y = np.asarray(res.outputs)[1]
    # named while the output is within a few reference levels; by the trial's end it is past 1e9
    assert np.max(np.abs(y[:first["t"] + 1])) < 4 * proc.reference_level < 1e9 < np.max(np.abs(y))
    assert res.status.startswith("delay flagged: trial 1")


def test_stop_sends_zeros_keeps_the_completed_trials_and_learns_nothing(proc, law, tmp_path):
    plant = Recorder(ilc.add_input_delay(proc.plant, 5))
    store = tmp_path / "exp.jsonl"
    ex = ilc.Experiment(law, proc, plant, contains_delay=True, watch_delay="stop", store=store)
    with pytest.warns(ilc.ModelWarning, match="the experiment stops"):
        res = ex.run(5)
    assert res.rms.shape == (1,) and res.status.startswith("stopped by the delay watch: trial 1")
    t = ex.stopped["t"]
    sent = np.array(plant.sent)
    tau = 4
    trial1 = sent[-(proc.samples + tau):]                # the stopped trial: tau before it, then T samples
    assert np.all(trial1[tau + t:] == 0) and np.any(trial1[:tau + t] != 0) and np.all(np.isfinite(sent))
    assert len(store.read_text().splitlines()) == 2       # the header and trial 0: the stopped one is not kept
    again = ilc.Experiment(law, proc, ilc.add_input_delay(proc.plant, 4), contains_delay=True)
    fresh = again.run(1)
    # the learning state is the one trial 0 left: the next trial uses the same set-point as a fresh run's
    assert ex.runtime.trial == 1
    np.testing.assert_array_equal(ex.runtime.setpoint, again.runtime.setpoint)
    assert fresh.status == "ok"


def test_no_alarm_on_a_plant_of_the_laws_delay_under_uncertainty_and_noise(proc):
    # the extremes of what was measured when WATCH_EVIDENCE = 3 was set (Cases 1-3, kappa -0.5 / 0 / 0.5,
    # noise 0 / 1 % / 5 % of the reference level: a residual ratio of at most 1.58, no flag)
    D, Fa, Fb = uncertainty_of(proc)
    for case in (1, 3):
        law = ilc.cases.paper_gains(case, "indirect").with_tau(4)
        for kappa in (-0.5, 0.5):
            plant = ilc.add_input_delay(ct.ss(proc.A + kappa * D @ Fa, proc.B + kappa * D @ Fb, proc.C, 0,
                                              proc.plant.dt), 4)
            for noise in (None, 3.0, 15.0):
                ex = ilc.Experiment(law, proc, plant, contains_delay=True, watch_delay="warn", noise=noise, seed=1)
                with warnings.catch_warnings():
                    warnings.simplefilter("error", ilc.ModelWarning)
                    res = ex.run(5)
                assert ex.flags == [] and res.status == "ok", (case, kappa, noise)


def test_the_correlation_check_misleads_on_closed_loop_records(proc, law):
    # one trial of the law on a delay-6 plant: the input is correlated with the output at every lag
    # (the feedback), so the cross-check widens the interval to hold the law's delay; the least-squares
    # interval alone is the plant's delay
    ex = ilc.Experiment(law, proc, ilc.add_input_delay(proc.plant, 6), contains_delay=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.DivergenceWarning)
        res = ex.run(2)
        y, u = np.asarray(res.outputs)[1], np.asarray(res.inputs)[1]
    # inputs[s] is the command issued at s - 4 (from t = -4); the outputs at -4..-1 are the plant at rest
    U, Y = u[:30], np.concatenate([np.zeros(4), y[:26]])
    wide = ilc.estimate_delay(U, Y, proc, candidates=range(0, 10))
    tight = ilc.estimate_delay(U, Y, proc, candidates=range(0, 10), cross_check=False)
    assert tight.interval == (6, 6) and tight.delay == 6
    assert wide.interval[0] <= 4 <= wide.interval[1]     # widened to the law's own: a watch would miss it


def _coupled():
    """A stable, coupled 2 x 2 process of four states."""
    A = np.array([[0.8, 0.1, 0, 0], [0, 0.7, 0.2, 0], [0, 0, 0.6, 0.1], [0.05, 0, 0, 0.5]])
    B = np.array([[1, 0], [0, 0.5], [0.3, 1], [0, 0.2]])
    C = np.array([[1, 0, 0.5, 0], [0, 1, 0, 1]])
    return ilc.BatchProcess(plant=ct.ss(A, B, C, np.zeros((2, 2)), 1), Bd=np.zeros((4, 1)), tau=2, alpha=200,
                            reference=np.ones((2, 201)), name="coupled 2x2")


def test_the_delay_of_a_plant_of_several_inputs_and_outputs():
    # one delay common to the inputs (the process's input delay), records as python-control's (ch, T)
    two = _coupled()
    u = np.random.default_rng(0).standard_normal((2, two.samples))
    for d in range(13):
        y = ct.forced_response(ilc.add_input_delay(two.plant, d), U=u).outputs
        est = ilc.estimate_delay(u, y, two)
        assert est.delay == d and est.interval == (d, d) and est.correlation_delay == d, d
        for seed in range(3):       # white noise of 1 % of each output's peak: the interval holds the truth
            noisy = y + 0.01 * np.abs(y).max(axis=1, keepdims=True) * np.random.default_rng(seed).standard_normal(y.shape)
            lo, hi = ilc.estimate_delay(u, noisy, two).interval
            assert lo <= d <= hi, (d, seed)
    with pytest.raises(ilc.DimensionError, match="expected 2 channel"):
        ilc.estimate_delay(u[0], y, two)
    with pytest.raises(ilc.InsufficientDataError, match="rank deficient"):
        ilc.estimate_delay(np.vstack([u[0], 0 * u[1]]), y, two)         # one input silent


def test_the_watch_on_a_plant_of_two_inputs_and_outputs():
    # the 2 x 2 batch reactor and its designed law (delay 2): flagged in its first trial with commands on
    # plants of delay 1 and 3, named right; silent on its own delay
    reactor = ilc.cases.batch_reactor(tau=2)
    law = ilc.design_indirect_ilc(reactor, ilc.design_inner_loop(reactor), disturbance="repetitive").law
    for d in (1, 2, 3):
        ex = ilc.Experiment(law, reactor, ilc.add_input_delay(reactor.plant, d), contains_delay=True,
                            watch_delay="warn")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ilc.ModelWarning)
            warnings.simplefilter("ignore", ilc.DivergenceWarning)
            ex.run(2)
        if d == 2:
            assert ex.flags == []
        else:
            assert ex.flags[0]["trial"] == 1 and ex.flags[0]["delay"] == d and ex.flags[0]["interval"] == [d, d]
    rt = ilc.Runtime(law, reactor, watch_delay=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.ModelWarning)
        assert _runtime_trials(rt, ilc.add_input_delay(reactor.plant, 3), 2) == [0, 1]
    assert rt.delay_flags[0].estimate.delay == 3


def test_the_adaptive_experiment_on_a_plant_of_two_inputs_and_outputs():
    # the coupled 2 x 2 plant, its delay known to 1..4: the range law to start, the switch to the delay the
    # two channels' records pin, and the learning to the reference (below 1e-12 of it by trial 20)
    two = _coupled()
    short = dataclasses.replace(two, alpha=60, reference=np.vstack([np.sin(np.linspace(0, np.pi, 61)), 0.5 * np.ones(61)]),
                                tau_range=(1, 4))
    rd = ilc.design_over_delays(short)
    ex = ilc.Experiment(rd, short, ilc.add_input_delay(short.plant, 3), contains_delay=True, adapt_delay=True)
    res = ex.run(21)
    assert ex.switch["after_trial"] == 1 and ex.switch["delay"] == 3 and ex.switch["interval"] == [3, 3]
    r_rms = np.sqrt(np.mean(np.asarray(short.reference)[:, 1:] ** 2))
    assert res.rms[20] < 1e-12 * r_rms and np.max(res.rms[1:]) <= res.rms[0] * (1 + 1e-12)


def test_bad_watch_settings(proc, law):
    with pytest.raises(ValueError, match="watch_delay"):
        ilc.Experiment(law, proc, proc.plant, watch_delay="loud")
    with pytest.raises(TypeError, match="cross_check"):
        ilc.estimate_delay(np.ones(50), np.ones(50), proc, cross_check="yes")


def _runtime_trials(rt, sys, trials):
    """``rt`` on a plant that delays its input itself (``sys``), as a rig would run it: each trial the
    commands issued before it sent at rest, then one command per measured output."""
    flags = []
    for _ in range(trials):
        x = np.zeros(sys.nstates)
        for u in rt.begin_trial():
            x = sys.A @ x + sys.B @ u
        for _t in range(rt.T):
            u = rt.step(sys.C @ x)
            x = sys.A @ x + sys.B @ u
        rt.end_trial()
        flags.append(len(rt.delay_flags))
    return flags


@pytest.mark.parametrize("d", [2, 5, 6])
def test_the_runtime_watches_as_the_experiment_does(proc, law, d):
    sys = ilc.add_input_delay(proc.plant, d)
    ex = ilc.Experiment(law, proc, sys, contains_delay=True, watch_delay="warn")
    rt = ilc.Runtime(law, proc, watch_delay=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ex.run(2)
        counts = _runtime_trials(rt, sys, 2)
    assert counts == [0, 1]                                  # trial 0 (set-point 0) has no commands to judge
    flag, theirs = rt.delay_flags[0], ex.flags[0]
    assert flag.trial == 1 and flag.estimate.delay == d and flag.estimate.interval == (d, d)
    if d >= 4:      # no command reaches the plant before the trial: the two see the same records
        assert flag.t == theirs["t"]
    else:           # the runtime takes the outputs before the trial as y(0); the experiment measured them
        assert abs(flag.t - theirs["t"]) <= 10
    messages = [str(w.message) for w in caught if issubclass(w.category, ilc.ModelWarning)]
    assert sum(f"looks like {d} samples" in m for m in messages) == 2      # the experiment's and the runtime's


def test_the_runtime_watch_is_silent_on_the_laws_own_delay_and_refuses_bad_settings(proc, law):
    rt = ilc.Runtime(law, proc, watch_delay=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ilc.ModelWarning)
        assert _runtime_trials(rt, ilc.add_input_delay(proc.plant, 4), 3) == [0, 0, 0]
    with pytest.raises(TypeError, match="watch_delay: expected True or False, got 'warn'"):
        ilc.Runtime(law, proc, watch_delay="warn")


# -- the experiment that adapts to the delay it measures ---------------------------------------------

@pytest.fixture(scope="module")
def range_law(proc):
    return ilc.design_over_delays(proc, ilc.cases.paper_gains(1, "indirect"))


@pytest.mark.parametrize("d", [3])     # every delay 2..8 measured in the guide; one here (the suite's time)
def test_the_adaptive_experiment_learns_on_a_plant_of_any_delay_of_the_range(proc, range_law, d):
    # the target (tau_range 2..8 at tau 4): RMS below 1 % of the reference's RMS by trial 30, no
    # trial above trial 0's; the delay it switches for is the plant's (built here)
    ex = ilc.Experiment(range_law, proc, ilc.add_input_delay(proc.plant, d), contains_delay=True, adapt_delay=True)
    res = ex.run(31)
    assert ex.switch["after_trial"] == 1 and ex.switch["delay"] == d and ex.switch["interval"] == [d, d]
    assert ilc.law_from_dict(ex.switch["law"]).tau == d
    r_rms = np.sqrt(np.mean(np.asarray(proc.reference)[1:] ** 2))
    assert res.rms[30] < 0.01 * r_rms and np.max(res.rms[1:]) <= res.rms[0]
    assert res.rms[2] == pytest.approx(res.rms[0], rel=1e-12)   # the new law from rest: trial 0's error
    # the switch designs on the delay-free model; the same scheme designed on the loop that runs at d (its
    # LMIs over the register of d samples) gives the same inner loop and the same certified rate, and
    # learning gains equal to 1e-3: the rate objective fixes the rate on its grid, and the gains within it
    # are the margin's maximiser, which the two problems place a little apart
    at_d = dataclasses.replace(proc, tau=d, tau_range=None)
    inner = ilc.design_inner_loop(at_d, radius=0.0)
    causal = ilc.design_indirect_ilc(at_d, inner, objective="nominal_rate").law
    switched = ilc.law_from_dict(ex.switch["law"])
    for k in ("L", "K1", "K2"):
        np.testing.assert_allclose(getattr(switched, k), getattr(causal, k), rtol=1e-6, atol=1e-9)
    for k in ("K3", "K4"):
        np.testing.assert_allclose(getattr(switched, k), getattr(causal, k), rtol=1e-3)
    assert ilc.certified_rate(at_d, switched, radius=0.0).rate == ilc.certified_rate(at_d, causal, radius=0.0).rate


def test_an_adapted_experiment_resumes_as_if_never_stopped(proc, range_law, tmp_path):
    plant = ilc.add_input_delay(proc.plant, 4)       # the range law's own delay is 8: a switch all the same
    whole = ilc.Experiment(range_law, proc, plant, contains_delay=True, adapt_delay=True).run(6)
    store = tmp_path / "adapt.jsonl"
    first = ilc.Experiment(range_law, proc, plant, contains_delay=True, adapt_delay=True, store=store)
    first.run(2)                                     # the switch happens after trial 1: in the store
    again = ilc.Experiment(range_law, proc, plant, contains_delay=True, adapt_delay=True, store=store)
    res = again.run(6)
    assert again.switch["delay"] == 4 and again.switch["after_trial"] == 1
    np.testing.assert_array_equal(res.rms, whole.rms)
    np.testing.assert_array_equal(res.outputs, whole.outputs)
    # a store of an experiment that does not adapt is another experiment
    with pytest.raises(ValueError, match="holds another experiment"):
        ilc.Experiment(range_law, proc, plant, contains_delay=True, store=store).run(6)


def test_the_adaptive_experiment_with_a_direct_law(tmp_path):
    # a direct law for the range to start (its feed-forward filtered), then (60) designed for the delay the
    # data give; stopped after the switch and resumed from its store, its trials are the kernel's: the range
    # law's on the plant's delay, then the switched law's from rest
    wide = dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6))
    start = ilc.design_over_delays(wide, ilc.cases.paper_gains(2, "direct")).law
    plant = ilc.add_input_delay(wide.plant, 6)
    store = tmp_path / "direct.jsonl"
    ilc.Experiment(start, wide, plant, contains_delay=True, adapt_delay=True, store=store).run(3)
    again = ilc.Experiment(start, wide, plant, contains_delay=True, adapt_delay=True, store=store)
    rms = again.run(21).rms
    assert again.switch["after_trial"] == 1 and again.switch["delay"] == 6
    switched = ilc.law_from_dict(again.switch["law"])
    assert isinstance(switched, ilc.DirectLaw) and switched.tau == 6 and not switched.filtered
    r_rms = np.sqrt(np.mean(np.asarray(wide.reference)[1:] ** 2))
    assert rms[20] < 0.01 * r_rms and np.max(rms[1:]) <= rms[0] * (1 + 1e-12)
    before = ilc.DirectILCLoop(wide, start).run(2, delay=6).rms
    after = ilc.DirectILCLoop(dataclasses.replace(wide, tau=6, tau_range=None), switched).run(19).rms
    np.testing.assert_allclose(rms[:2], before, rtol=1e-8)
    np.testing.assert_allclose(rms[2:], after, rtol=1e-8, atol=1e-12)


def test_the_reproductions_adaptive_row(proc, range_law, tmp_path):
    # what the full `reproduce` draws in fig. 18 (there from the direct range law; here from the indirect
    # one of the fixture, which the suite designs once): the experiment on a plant of delay 3 (in the range:
    # it switches for 3, the plant's, built here) and of delay 1 (outside: no switch, the starting law's
    # trials, which are the kernel's on delay 1)
    from ilc_control.paper.delay_errors import ADAPT_RANGES, adaptive_row

    assert ADAPT_RANGES[4] == proc.tau_range
    start = range_law.law
    row = adaptive_row(4, 30, start=start, delays=(1, 3))
    assert row["kind"] == "adaptive" and row["range"] == [2, 8] and row["design_tau"] == start.tau
    inside, outside = row["runs"]["3"], row["runs"]["1"]
    r_rms = np.sqrt(np.mean(np.asarray(proc.reference)[1:] ** 2))
    assert inside["switched_to"] == 3 and inside["tolerates"] and inside["rms_final"] < 0.01 * r_rms
    assert outside["switched_to"] is None
    span = dataclasses.replace(proc, tau_range=(1, 8))
    kernel = ilc.ILCLoop(span, start).run(30, delay=1, keep="rms").rms
    assert outside["rms_final"] == pytest.approx(kernel[-1], rel=1e-8)
    assert outside["rms_trial0"] == pytest.approx(kernel[0], rel=1e-10)
    # asked for by a flag; a flag that is not one is refused before anything is written
    from ilc_control.__main__ import build_parser
    from ilc_control.paper.reproduce import reproduce

    # in the full run by default (None), not in a quick one; a flag either way
    assert build_parser().parse_args(["reproduce"]).adaptive is None
    assert build_parser().parse_args(["reproduce", "--adaptive"]).adaptive is True
    assert build_parser().parse_args(["reproduce", "--no-adaptive"]).adaptive is False
    with pytest.raises(TypeError, match=r"adaptive: expected True, False or None \(the full run's default\), got 'yes'"):
        reproduce(tmp_path / "out", adaptive="yes")
    assert not (tmp_path / "out").exists()


def test_adaptation_refuses_what_it_cannot_do(proc, law):
    with pytest.raises(ValueError, match="certified over the process's delays 2..8"):
        ilc.Experiment(law, proc, proc.plant, adapt_delay=True)          # the paper's law: 4 only
    with pytest.raises(ValueError, match="tau_range"):
        one = ilc.cases.injection_molding(tau=4)
        ilc.Experiment(law, one, one.plant, adapt_delay=True)
    with pytest.raises(TypeError, match="adapt_delay"):
        ilc.Experiment(law, proc, proc.plant, adapt_delay="yes")
