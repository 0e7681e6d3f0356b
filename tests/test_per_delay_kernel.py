"""The set-point learnt per delay in the kernel (ILCLoop.run(..., learn_per_delay=True)): the experiment's
rule with each trial's delay the run's, judged against the experiment on a plant whose delay changes from
trial to trial (its own naming, checked to name every trial right), against the lifted recursion of
test_per_delay (written from the rule's definition), between the serial and the block kernels, and by a
closed form for a constant delay."""

import dataclasses
import warnings

import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.analysis.delay import setpoint_map
from test_per_delay import Switching, _lifted, _sequence


def test_the_kernel_learns_per_delay_as_the_experiment_and_the_rule_do(trial_wide, trial_law):
    seq = _sequence(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.ModelWarning)
        ex = ilc.Experiment(trial_law, trial_wide, Switching(trial_wide.plant, seq), contains_delay=True,
                            learn_per_delay=True)
        want = ex.run(31)
    assert ex.per_delay.named == [None] + [int(d) for d in seq[1:]]       # the experiment named them right
    got = ilc.ILCLoop(trial_wide, trial_law).run(31, delay=seq, learn_per_delay=True)
    np.testing.assert_allclose(got.rms, want.rms, rtol=1e-10, atol=1e-10 * want.rms[0])
    np.testing.assert_allclose(got.outputs, want.outputs, rtol=0, atol=1e-9 * np.max(np.abs(want.outputs)))
    np.testing.assert_allclose(got.rms, _lifted(trial_wide, trial_law, seq), rtol=0, atol=1e-9 * got.rms[0])
    # without it, the law's own learning: another run (the range law's), which the 5 % target separates
    plain = ilc.ILCLoop(trial_wide, trial_law).run(31, delay=seq, keep="rms").rms
    assert got.rms[30] <= 0.05 * got.rms[0] < plain[30]


def test_the_serial_and_the_block_kernels_learn_alike_and_the_uncertainty_runs(trial_wide, trial_law):
    seq = _sequence(10)
    loop = ilc.ILCLoop(trial_wide, trial_law)
    one = loop.run(31, delay=seq, learn_per_delay=True, keep="rms").rms            # serial: one realisation
    many = loop.run(31, delay=seq, learn_per_delay=True, keep="rms", realisations=9).rms   # block kernel
    np.testing.assert_allclose(many, np.tile(one, (9, 1)), rtol=1e-12, atol=0)
    # a Delta(t) drawn anew each trial, radius 0.02 (the per-delay certificate covers a Delta repeated on every
    # trial, not this): every realisation stays finite, none is above trial 0, and each meets the issue's
    # 5 % (measured 4.24-4.65 % on these nine; 4.96 % the worst of 1000 in benchmarks/bench_delay.py)
    small = dataclasses.replace(trial_wide, uncertainty=dataclasses.replace(trial_wide.uncertainty, radius=0.02))
    fresh = ilc.ILCLoop(small, trial_law).run(31, delay=seq, learn_per_delay=True, keep="rms", uncertainty="fresh",
                                              realisations=9, seed=1).rms
    assert np.all(np.isfinite(fresh)) and np.all(fresh[:, 1:] <= fresh[:, :1])
    assert np.all(fresh[:, 30] <= 0.05 * fresh[:, 0])


def test_one_delay_learns_in_one_trial_the_least_squares_set_point(trial_wide, trial_law):
    # a constant delay on the model: trial 1's target is the reference itself (e + G v = r), so trial 2 runs
    # the least-squares set-point of G_d v = r over t = 1..alpha and its error is that fit's residual
    d = 5
    rms = ilc.ILCLoop(trial_wide, trial_law).run(4, delay=d, learn_per_delay=True).rms
    G = setpoint_map(trial_wide, trial_law, d)
    r = np.asarray(trial_wide.reference, dtype=float).reshape(-1)
    v = np.linalg.lstsq(G[1:], r[1:], rcond=None)[0]
    residual = np.sqrt(np.sum((r - G @ v)[1:] ** 2) / (trial_wide.samples - 1))
    assert rms[2] == pytest.approx(residual, rel=1e-8, abs=1e-9 * rms[0])
    assert rms[3] == pytest.approx(residual, rel=1e-8, abs=1e-9 * rms[0])       # nothing more to learn


def test_bad_input(trial_wide, trial_law):
    loop = ilc.ILCLoop(trial_wide, trial_law)
    with pytest.raises(TypeError, match="learn_per_delay: expected True or False, got 'yes'"):
        loop.run(3, delay=4, learn_per_delay="yes")
    with pytest.raises(ValueError, match="changes within the trial"):
        loop.run(3, delay=np.full((3, trial_wide.samples), 4), learn_per_delay=True)
    with pytest.raises(ValueError, match="model='causal'"):
        ilc.ILCLoop(trial_wide, ilc.cases.paper_gains(1, "indirect")).run(3, model="delay_free", learn_per_delay=True)
    direct = ilc.design_over_delays(trial_wide, ilc.cases.paper_gains(2, "direct")).law
    with pytest.raises(TypeError, match="expected an indirect law"):
        ilc.DirectILCLoop(trial_wide, direct).run(3, delay=4, learn_per_delay=True)
