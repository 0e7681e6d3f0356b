"""The set-point learnt per delay (Experiment(..., learn_per_delay=True)) on a plant whose delay changes
from trial to trial (ilc.plant_with_trial_delays, itself checked against python-control): judged against the lifted recursion written here from the rule's definition, the
issue's 5 % target, the range law without it, and a resumed store."""

import dataclasses
import warnings

import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.analysis.delay import filter_matrix, setpoint_map, update_matrix


def Switching(plant, seq, first_trial=0):
    return ilc.plant_with_trial_delays(plant, [int(d) for d in seq], first_trial=first_trial)


def _sequence(seed):
    return np.random.default_rng(seed).integers(3, 7, size=31)


def _lifted(proc, law, seq):
    """The rule by its definition: trial 0 the law's own update (nothing issued yet to estimate a delay
    from), then each delay's target ``e + G_d v`` averaged over its trials, the set-point the least squares
    over the delays seen, each once; the RMS (57) of every trial."""
    T, p = proc.samples, proc.n_outputs
    r = np.asarray(proc.reference, dtype=float).reshape(-1)
    G = {d: setpoint_map(proc, law, d) for d in proc.delays}
    Lam, Q = update_matrix(law, T, p), filter_matrix(law, T, p)
    v, targets, counts, out = np.zeros(T * p), {}, {}, []
    for k, d in enumerate(seq):
        e = r - G[d] @ v
        out.append(np.sqrt(np.sum(e[p:] ** 2) / (T - 1)))
        if k == 0:
            v = Q @ (v + Lam @ e)
            continue
        n = counts.get(d, 0)
        targets[d] = (e + G[d] @ v) if n == 0 else targets[d] + (e + G[d] @ v - targets[d]) / (n + 1)
        counts[d] = n + 1
        seen = sorted(targets)
        v = np.linalg.lstsq(np.vstack([G[x][p:] for x in seen]), np.concatenate([targets[x][p:] for x in seen]),
                            rcond=None)[0]
    return np.array(out)


@pytest.mark.parametrize("seed", [3, 10])
def test_the_set_point_learnt_per_delay_is_the_rule_and_reaches_5_percent_where_the_range_law_does_not(
        trial_wide, trial_law, seed):
    seq = _sequence(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.ModelWarning)
        ex = ilc.Experiment(trial_law, trial_wide, Switching(trial_wide.plant, seq), contains_delay=True,
                            learn_per_delay=True)
        rms = ex.run(31).rms
    # each trial's delay read from its records (trial 0 issues nothing: no estimate, the law's own update)
    assert ex.per_delay.named == [None] + [int(d) for d in seq[1:]]
    np.testing.assert_allclose(rms, _lifted(trial_wide, trial_law, seq), rtol=0, atol=1e-9 * rms[0])
    # the issue's target: after 30 trials at most 5 % of trial 0's, no trial above it
    assert rms[30] <= 0.05 * rms[0] and np.all(rms[1:] <= rms[0])
    # the range law alone, on the same sequence (the kernel): above it on these two draws (5.2 % and 8.5 %;
    # 15 of the bench's 50 draws)
    plain = ilc.ILCLoop(trial_wide, trial_law).run(31, delay=seq, keep="rms").rms
    assert plain[30] > 0.05 * plain[0]


def test_with_measurement_noise_each_trial_s_delay_is_still_read_and_the_target_still_reached(trial_wide, trial_law):
    # white noise of 1 % of the reference's peak (the level for estimate_delay): every trial's delay
    # is still the one the plant ran, the RMS (noise included, about 1.2 % of trial 0's) still ends under 5 %
    seq = _sequence(10)
    peak = float(np.max(np.abs(trial_wide.reference)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.ModelWarning)
        ex = ilc.Experiment(trial_law, trial_wide, Switching(trial_wide.plant, seq), contains_delay=True,
                            learn_per_delay=True, noise=0.01 * peak, seed=1)
        rms = ex.run(31).rms
    assert ex.per_delay.named[1:] == [int(d) for d in seq[1:]]
    assert rms[30] <= 0.05 * rms[0] and np.all(rms[1:] <= rms[0])
    # before any set-point there is nothing to tell the delays apart: no delay named, the law's own update
    assert "no delay's plant explains the trial better" in ex._trials[0]["per_delay"]["reason"]


def test_a_resumed_store_gives_the_uninterrupted_run_bitwise(trial_wide, trial_law, tmp_path):
    seq = _sequence(0)
    whole = ilc.Experiment(trial_law, trial_wide, Switching(trial_wide.plant, seq), contains_delay=True,
                           learn_per_delay=True)
    full = whole.run(16).rms
    store = tmp_path / "per_delay.jsonl"
    first = ilc.Experiment(trial_law, trial_wide, Switching(trial_wide.plant, seq), contains_delay=True,
                           learn_per_delay=True, store=store)
    first.run(9)
    plant = Switching(trial_wide.plant, seq, first_trial=9)       # rebuilt where the stored trials ended
    again = ilc.Experiment(trial_law, trial_wide, plant, contains_delay=True, learn_per_delay=True, store=store)
    assert np.array_equal(again.run(16).rms, full) and again.per_delay.named == whole.per_delay.named
    # a store of this experiment is not resumed by one that does not learn per delay
    with pytest.raises(ilc.StoreError, match="holds another experiment .its learn_per_delay differ"):
        ilc.Experiment(trial_law, trial_wide, Switching(trial_wide.plant, seq), contains_delay=True,
                       store=store).run(17)


def test_what_the_per_delay_learning_refuses(trial_wide, trial_law):
    plant = Switching(trial_wide.plant, _sequence(0))
    with pytest.raises(TypeError, match="learn_per_delay: expected True or False, got 'yes'"):
        ilc.Experiment(trial_law, trial_wide, plant, contains_delay=True, learn_per_delay="yes")
    with pytest.raises(ValueError, match="not with adapt_delay"):
        ilc.Experiment(trial_law, trial_wide, plant, contains_delay=True, learn_per_delay=True, adapt_delay=True)
    with pytest.raises(TypeError, match="expected an indirect law"):
        ilc.Experiment(ilc.cases.paper_gains(2, "direct").with_tau(4), trial_wide, plant, contains_delay=True,
                       learn_per_delay=True)
    with pytest.raises(ValueError, match="states one delay"):
        ilc.Experiment(trial_law, dataclasses.replace(trial_wide, tau=5, tau_range=None), plant, contains_delay=True,
                       learn_per_delay=True)
    # the paper's law is unstable within the trial one sample off its delay: refused, naming the delays
    with pytest.raises(ValueError, match=r"it is not at \[3, 5, 6\]"):
        ilc.Experiment(ilc.cases.paper_gains(1, "indirect").with_tau(4), trial_wide, plant, contains_delay=True,
                       learn_per_delay=True)


def test_a_plant_with_a_delay_per_trial_is_python_control_s_delayed_plant_in_each_trial(trial_wide):
    # each trial against control.forced_response of ilc.add_input_delay(plant, d), from rest
    import control as ct

    delays = [4, 6, 0, 3]
    plant = ilc.plant_with_trial_delays(trial_wide.plant, delays)
    rng = np.random.default_rng(5)
    for k, d in enumerate(delays):
        u = rng.standard_normal(40)
        y = [plant.reset()] + [plant.step(u[t]) for t in range(39)]
        assert plant.trial == k
        want = ct.forced_response(ilc.add_input_delay(trial_wide.plant, d), T=np.arange(40), U=u).outputs
        np.testing.assert_allclose(np.ravel(y), want, rtol=0, atol=1e-12 * np.abs(want).max())
    with pytest.raises(ValueError, match="given for 4 trials; trial 4 was begun"):
        plant.reset()
    # a plant rebuilt to resume is the same plant to a store, whatever trial it starts at
    assert ilc.plant_with_trial_delays(trial_wide.plant, delays, first_trial=2).fingerprint() == plant.fingerprint()
    assert ilc.plant_with_trial_delays(trial_wide.plant, [4, 6, 0, 4]).fingerprint() != plant.fingerprint()


@pytest.mark.parametrize("args, exc, words", [
    (dict(delays=[4, -1]), ValueError, "at least 0 samples, got -1"),
    (dict(delays=[4.5, 3]), TypeError, "a sequence of integers, one per trial"),
    (dict(delays=[]), TypeError, "a sequence of integers"),
    (dict(delays=[4, 5], first_trial=2), ValueError, r"first_trial: expected a trial in 0..1, got 2"),
])
def test_what_a_plant_with_a_delay_per_trial_refuses(trial_wide, args, exc, words):
    with pytest.raises(exc, match=words):
        ilc.plant_with_trial_delays(trial_wide.plant, **args)
    import control as ct

    with pytest.raises(ValueError, match="expected a discrete control.StateSpace"):
        ilc.plant_with_trial_delays(ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), [4])


def test_a_plant_of_two_inputs_and_outputs_has_each_trial_s_delay_named_from_both_channels():
    # the coupled 2 x 2 process of the watch's tests, its delay drawn each trial from 1..4: every trial from 1
    # on named right (the commands and outputs of both channels in one residual), no trial above trial 0
    from test_watch import _coupled

    two = dataclasses.replace(_coupled(), alpha=60, tau_range=(1, 4), delay_varies="trial",
                              reference=np.vstack([np.sin(np.linspace(0, np.pi, 61)), 0.5 * np.ones(61)]))
    law = ilc.design_over_delays(two).law
    seq = [int(d) for d in np.random.default_rng(0).integers(1, 5, size=16)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.ModelWarning)
        ex = ilc.Experiment(law, two, Switching(two.plant, seq), contains_delay=True, learn_per_delay=True)
        rms = ex.run(16).rms
    assert ex.per_delay.named == [None] + seq[1:]
    assert np.all(rms[1:] <= rms[0])
