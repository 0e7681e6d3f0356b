"""What reaches a plant fails safe: no non-finite command, a trial aborted keeps the learning state, a
plant that raises or blows up leaves the experiment resumable, and a store is never read wrong.

The references are the runs without the fault (bit for bit) and the issue's probes on main, where one
sensor glitch gave 189 NaN commands and a plant raising left the experiment unable to run again.
"""

import json
import threading
import time
import warnings

import numpy as np
import pytest

import ilc_control as ilc


def _trial(rt, ys):
    rt.begin_trial()
    out = [rt.step([y]) for y in ys]
    rt.end_trial()
    return np.array(out)


def test_a_sensor_glitch_gives_no_non_finite_command(proc, law):
    rt = ilc.Runtime(law, proc, u_min=-50, u_max=50)
    _trial(rt, np.zeros(proc.samples))
    before = rt.state()
    rt.begin_trial()
    issued = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # numpy's overflow inside the observer
        with pytest.raises(ilc.UnsafeCommandError, match="not issued; the trial is aborted"):
            for t in range(proc.samples):
                issued.append(rt.step([1e308 if t == 50 else 0.0]))
    assert len(issued) >= 50 and all(np.all(np.isfinite(u)) and np.all(np.abs(u) <= 50) for u in issued)
    assert rt.t is None and rt.state() == before            # nothing learnt, nothing half-done


def test_an_aborted_trial_is_repeated_as_if_it_had_not_begun(proc, law):
    ys = 300 * np.sin(np.arange(proc.samples) / 7)
    a, b = ilc.Runtime(law, proc), ilc.Runtime(law, proc)
    for rt in (a, b):
        _trial(rt, ys)
    a.begin_trial()
    for t in range(60):
        a.step([ys[t] + 5.0])
    a.abort_trial()
    with pytest.raises(RuntimeError, match="no trial is running"):
        a.abort_trial()
    np.testing.assert_array_equal(_trial(a, ys), _trial(b, ys))
    assert a.state() == b.state()


class Flaky:
    """The model behind reset/step, raising once at (trial, t)."""

    def __init__(self, proc, fail_at=None):
        self.sys, self.fail_at, self.trial = ilc.add_input_delay(proc.plant, proc.tau), fail_at, -1

    def reset(self):
        self.trial += 1
        self.t, self.x = -1, np.zeros(self.sys.nstates)
        return self.sys.C @ self.x

    def step(self, u):
        self.t += 1
        if self.fail_at == (self.trial, self.t):
            raise ConnectionError("the rig stopped answering")
        self.x = self.sys.A @ self.x + self.sys.B @ np.asarray(u, dtype=float).reshape(-1)
        return self.sys.C @ self.x

    def fingerprint(self):  # the same rig whether or not it will fail: the store must resume it
        return "model rig"


def test_a_plant_that_raises_aborts_the_trial_and_the_experiment_resumes(proc, law, tmp_path):
    store = tmp_path / "exp.jsonl"
    whole = ilc.Experiment(law, proc, Flaky(proc), contains_delay=True).run(5)
    ex = ilc.Experiment(law, proc, Flaky(proc, fail_at=(2, 30)), contains_delay=True, store=store)
    with pytest.warns(RuntimeWarning, match="trial 2 aborted.*ConnectionError: the rig stopped answering"):
        res = ex.run(5)
    assert res.rms.shape == (2,) and res.status.startswith("aborted: the plant raised ConnectionError")
    assert len(store.read_text().splitlines()) == 3          # the header and trials 0, 1
    again = ilc.Experiment(law, proc, Flaky(proc), contains_delay=True, store=store).run(5)
    np.testing.assert_array_equal(again.rms, whole.rms)     # trial 2 repeated: as if nothing had happened
    np.testing.assert_array_equal(again.outputs, whole.outputs)


class Hangs(Flaky):
    """A rig that stops answering at (trial, t) until it is released (a cable pulled, then plugged back)."""

    def __init__(self, proc, hang_at):
        super().__init__(proc)
        self.hang_at, self.released = hang_at, threading.Event()

    def step(self, u):
        if (self.trial, self.t + 1) == self.hang_at:
            self.released.wait(30)
        return super().step(u)


def test_a_rig_that_stops_answering_aborts_the_trial_in_time_and_resumes(proc, law, tmp_path):
    store = tmp_path / "exp.jsonl"
    whole = ilc.Experiment(law, proc, Flaky(proc), contains_delay=True).run(4)
    rig = Hangs(proc, hang_at=(1, 50))
    ex = ilc.Experiment(law, proc, rig, contains_delay=True, store=store, step_timeout=0.2)
    with pytest.warns(RuntimeWarning, match=r"trial 1 aborted.*TimeoutError: plant Hangs: step\(\) number 51"
                                            r" after reset\(\) did not answer within 0.2 s"):
        res = ex.run(4)
    assert res.rms.shape == (1,) and ex.plant._late.answered.locked()   # returned while the rig still hangs
    # still hung: the next run is refused at its first call, not queued behind the one that hangs
    with pytest.warns(RuntimeWarning, match=r"still busy with step\(\) number 51 .* reset\(\) is not sent"):
        assert ex.run(4).rms.shape == (1,)
    rig.released.set()              # the late step finishes; its answer is not used
    deadline = time.monotonic() + 20
    while ex.plant._late is not None and ex.plant._late.answered.locked() and time.monotonic() < deadline:
        time.sleep(0.01)
    again = ex.run(4)
    np.testing.assert_array_equal(again.rms, whole.rms)     # its late answer thrown away, trial 1 repeated
    np.testing.assert_array_equal(again.inputs, whole.inputs)


def test_a_step_timeout_must_be_a_positive_number(proc, law):
    for bad in (0, -1.0, float("nan"), "1"):
        with pytest.raises((ValueError, TypeError), match="step_timeout"):
            ilc.Experiment(law, proc, proc.plant, step_timeout=bad)


def test_a_plant_that_blows_up_returns_the_trials_marked_diverged(proc, law):
    class Blows(Flaky):
        def step(self, u):
            y = super().step(u)
            return y * np.inf if (self.trial, self.t) == (1, 40) else y

    ex = ilc.Experiment(law, proc, Blows(proc), contains_delay=True)
    with pytest.warns(ilc.DivergenceWarning):
        res = ex.run(4)
    assert res.rms.shape == (2,) and np.isinf(res.rms[1]) and res.diverged
    # the plant's 41st step (its samples -4 .. -1 come first, the delay being its own) gives y(37)
    assert res.status.startswith("diverged: the plant's output was not finite at t = 37 of trial 1")
    assert ex.runtime.t is None and ex.runtime.trial == 1    # not stuck: the next run repeats trial 1


@pytest.mark.parametrize("value, err, words", [
    (np.array([1 + 2j]), TypeError, "complex128 values"),
    (np.array([True]), TypeError, "bool values"),
    ("12", TypeError, "<U2 values"),
    (np.zeros(2), ilc.DimensionError, "shape (2,), expected 1 output value")])
def test_bad_plant_outputs_name_the_plant_and_the_sample(proc, law, value, err, words):
    class Odd(Flaky):
        def step(self, u):
            y = super().step(u)
            return value if self.t == 7 else y

    ex = ilc.Experiment(law, proc, Odd(proc), contains_delay=True)
    with pytest.raises(err, match=r"plant Odd: step\(\) at t = 3 returned " + words.replace("(", r"\(").replace(")", r"\)")):
        ex.run(2)
    assert ex.runtime.t is None                              # aborted, not stuck


def test_a_record_without_its_newline_loses_no_trial(proc, law, tmp_path):
    store = tmp_path / "exp.jsonl"
    ilc.Experiment(law, proc, proc.plant, store=store).run(3)
    text = store.read_text()
    store.write_text(text.rstrip("\n"))                      # the last record complete, its newline lost
    ilc.Experiment(law, proc, proc.plant, store=store).run(5)
    lines = store.read_text().splitlines()
    assert len(lines) == 6 and [json.loads(x).get("trial") for x in lines[1:]] == [0, 1, 2, 3, 4]
    whole = ilc.Experiment(law, proc, proc.plant).run(5)
    np.testing.assert_array_equal(ilc.Experiment(law, proc, proc.plant, store=store).run(5).rms, whole.rms)


def test_a_torn_header_is_written_again(proc, law, tmp_path):
    store = tmp_path / "exp.jsonl"
    store.write_text('{"experiment": {"sche')
    res = ilc.Experiment(law, proc, proc.plant, store=store).run(2)
    assert res.rms.shape == (2,) and "experiment" in json.loads(store.read_text().splitlines()[0])


def test_a_state_is_checked_field_by_field(proc, law):
    rt = ilc.Runtime(law, proc)
    _trial(rt, np.zeros(proc.samples))
    good = rt.state()
    for change, err, words in ((dict(trial=-5), ValueError, "state\\['trial'\\]"),
                               (dict(trial=3), ValueError, "the RMS of the 3 trials done"),
                               (dict(rms="x"), ValueError, "state\\['rms'\\]")):
        with pytest.raises(err, match=words):
            ilc.Runtime.from_state({**good, **change}, proc)
    with pytest.raises(ValueError, match="missing errors"):
        ilc.Runtime.from_state({k: v for k, v in good.items() if k != "errors"}, proc)
