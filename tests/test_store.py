"""An experiment's store is never wrong without saying so: sealed lines, the plant by its content, one
writer at a time, and a resume after SIGKILL at random moments equal to a run never interrupted.

The references are independent of the store's code: the SHA-256 of a line computed here with hashlib,
the uninterrupted run without a store (bit for bit), and the operating system's process states.
The probes are the hostile ones that passed on main before this layer (a learning state multiplied
by 1.5 and learnt on from, a store resumed on another StateSpace, two processes writing one store).
"""

import hashlib
import json
import os
import signal
import time
import warnings

import control as ct
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ilc_control as ilc
from ilc_control.deploy.store import read_store

TRIALS = 6


@pytest.fixture(scope="module")
def whole(proc, law):
    """The uninterrupted run, without a store: what every resumed one must equal bit for bit."""
    return ilc.Experiment(law, proc, proc.plant).run(80)


@pytest.fixture(scope="module")
def stored(tmp_path_factory, proc, law):
    path = tmp_path_factory.mktemp("exp") / "exp.jsonl"
    ilc.Experiment(law, proc, proc.plant, store=path).run(TRIALS)
    return path


def _lines(path):
    return [json.loads(x) for x in path.read_text().splitlines()]


def _write(path, objs):
    path.write_text("".join(json.dumps(o) + "\n" for o in objs))


def _first_float(obj):
    """A path to the first non-zero number inside a nested record (to edit it as an operator might)."""
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, list):
        items = enumerate(obj)
    else:
        return [] if isinstance(obj, float) and obj != 0 else None
    for k, v in items:
        sub = _first_float(v)
        if sub is not None:
            return [k, *sub]
    return None


def test_every_line_carries_the_sha256_of_its_canonical_json(stored):
    for obj in _lines(stored):
        body = {k: v for k, v in obj.items() if k != "sum"}
        canonical = json.dumps(body, sort_keys=True, separators=(",", ":")).encode()
        assert obj["sum"] == hashlib.sha256(canonical).hexdigest()


def test_a_learning_state_edited_by_hand_is_refused_not_learnt_on(tmp_path, stored, proc, law):
    objs = _lines(stored)
    where = _first_float(objs[2]["state"])
    node = objs[2]["state"]
    for k in where[:-1]:
        node = node[k]
    node[where[-1]] *= 1.5                                  # the probe: a state x 1.5, its checksum kept
    path = tmp_path / "s.jsonl"
    _write(path, objs)
    with pytest.raises(ilc.StoreTamperedError, match=r"line 3 \(trial 1\) does not match its checksum"):
        ilc.Experiment(law, proc, proc.plant, store=path).run(TRIALS + 2)
    assert _lines(path) == objs                             # refused, and nothing written


def test_a_header_edited_by_hand_is_refused(tmp_path, stored, proc, law):
    objs = _lines(stored)
    objs[0]["experiment"]["seed"] = 1
    path = tmp_path / "s.jsonl"
    _write(path, objs)
    with pytest.raises(ilc.StoreTamperedError, match=r"line 1 \(the header\)"):
        ilc.Experiment(law, proc, proc.plant, seed=1, store=path).run(TRIALS)


def test_a_store_is_refused_on_another_state_space_or_initial_state(tmp_path, stored, proc, law):
    # on main the RMS jumped from 0.43 to 88 at the join, without a message
    other = ct.ss(proc.plant.A * (1 + 1e-12), proc.plant.B, proc.plant.C, proc.plant.D, proc.plant.dt)
    for plant, kw in ((other, {}), (proc.plant, {"x0": [0.0, 1e-9]})):
        path = tmp_path / "s.jsonl"
        path.write_bytes(stored.read_bytes())
        with pytest.raises(ilc.StoreError, match=r"holds another experiment \(its plant differ"):
            ilc.Experiment(law, proc, plant, store=path, **kw).run(TRIALS + 1)
        assert path.read_bytes() == stored.read_bytes()
    # the same system built again is the same plant: the store resumes
    again = ct.ss(proc.plant.A.copy(), proc.plant.B, proc.plant.C, proc.plant.D, proc.plant.dt)
    path.write_bytes(stored.read_bytes())
    assert len(ilc.Experiment(law, proc, again, store=path).run(TRIALS + 1).rms) == TRIALS + 1


def _nonlinear(proc, gain):
    A, B, C = (np.asarray(M) for M in (proc.plant.A, proc.plant.B, proc.plant.C))

    def update(t, x, u, params):
        return A @ x + B @ (u * params.get("g", 1.0) * gain)

    return ct.nlsys(update, lambda t, x, u, params: C @ x, inputs=1, outputs=1, states=A.shape[0],
                    dt=proc.plant.dt)


def test_a_nonlinear_plant_is_told_by_its_parameters_and_what_its_functions_capture(tmp_path, proc, law):
    path = tmp_path / "nl.jsonl"
    ilc.Experiment(law, proc, _nonlinear(proc, 1.0), params={"g": 1.0}, store=path).run(2)
    for plant, params in ((_nonlinear(proc, 1.0), {"g": 1.01}),       # another parameter
                          (_nonlinear(proc, 1.01), {"g": 1.0})):      # another value in its closure
        with pytest.raises(ilc.StoreError, match="its plant differ"):
            ilc.Experiment(law, proc, plant, params=params, store=path).run(3)
    assert len(ilc.Experiment(law, proc, _nonlinear(proc, 1.0), params={"g": 1.0}, store=path).run(3).rms) == 3


def test_a_callable_noise_is_told_by_its_code(tmp_path, proc, law):
    path = tmp_path / "n.jsonl"

    def noise(rng, t):
        return 0.1 * rng.standard_normal(1)

    def louder(rng, t):
        return 0.2 * rng.standard_normal(1)

    louder.__qualname__ = noise.__qualname__                # the same name, another function
    ilc.Experiment(law, proc, proc.plant, noise=noise, store=path).run(2)
    with pytest.raises(ilc.StoreError, match="its noise differ"):
        ilc.Experiment(law, proc, proc.plant, noise=louder, store=path).run(3)


class Driver:
    """A rig's driver: the model behind reset()/step(u), with a serial number if it has one."""

    def __init__(self, proc, serial=None, go=None):
        self.sys, self.go = proc.plant, go
        if serial is not None:
            self.fingerprint = lambda: f"nozzle rig {serial}"

    def reset(self):
        while self.go is not None and not os.path.exists(self.go):
            time.sleep(0.005)                               # a rig not yet switched on
        self.x = np.zeros(self.sys.nstates)
        return self.sys.C @ self.x

    def step(self, u):
        self.x = self.sys.A @ self.x + self.sys.B @ np.asarray(u, dtype=float).reshape(-1)
        return self.sys.C @ self.x


def test_a_driver_without_a_fingerprint_is_warned_of_and_one_with_is_checked(tmp_path, proc, law):
    with pytest.warns(ilc.StoreWarning, match="has no fingerprint"):
        ilc.Experiment(law, proc, Driver(proc), contains_delay=False, store=tmp_path / "a.jsonl")
    path = tmp_path / "b.jsonl"
    with warnings.catch_warnings():
        warnings.simplefilter("error", ilc.StoreWarning)    # with a fingerprint, no warning
        ilc.Experiment(law, proc, Driver(proc, serial=1), store=path).run(2)
    with pytest.raises(ilc.StoreError, match="its plant differ"):
        ilc.Experiment(law, proc, Driver(proc, serial=2), store=path).run(3)


def test_a_store_of_the_earlier_schema_is_refused_with_how_to_go_on(tmp_path, stored, proc, law):
    objs = [{k: v for k, v in o.items() if k != "sum"} for o in _lines(stored)]
    objs[0]["experiment"]["schema"] = 1                     # as main wrote it: no checksums
    path = tmp_path / "old.jsonl"
    _write(path, objs)
    with pytest.raises(ilc.StoreError, match="earlier version of ilc-control .*schema 1.*start a new store"):
        ilc.Experiment(law, proc, proc.plant, store=path).run(TRIALS)


@pytest.mark.parametrize("bad", [None, "no state"])
def test_a_null_record_or_one_without_its_state_is_a_store_error_not_an_internal_one(tmp_path, stored,
                                                                                     proc, law, bad):
    # on main: AttributeError and KeyError
    from ilc_control._jsonl import seal
    objs = _lines(stored)[:3]
    path = tmp_path / "s.jsonl"
    if bad is None:
        text = "".join(json.dumps(o) + "\n" for o in objs) + "null\n"
        where = "line 4"
    else:
        rec = {k: v for k, v in objs[2].items() if k not in ("state", "sum")}
        rec["trial"] = 2
        text = "".join(json.dumps(o) + "\n" for o in objs) + json.dumps(seal(rec)) + "\n"
        where = "line 4 is not the sealed record of trial 2"
    path.write_text(text)
    with pytest.raises(ilc.StoreError, match=where):
        ilc.Experiment(law, proc, proc.plant, store=path).run(TRIALS)


def test_a_second_writer_is_refused_at_once_naming_the_holder(tmp_path, proc, law):
    from ilc_control._jsonl import Lock
    path = tmp_path / "s.jsonl"
    with Lock(path):                # held by this very thread: a writer that waited would wait forever
        with pytest.raises(ilc.StoreLockedError, match=f"process {os.getpid()} on "):
            ilc.Experiment(law, proc, proc.plant, store=path).run(2)
    assert len(ilc.Experiment(law, proc, proc.plant, store=path).run(2).rms) == 2   # released


def _child(fn):
    """Fork; the child runs ``fn`` and leaves with its return code, whatever happens."""
    pid = os.fork()
    if pid == 0:
        code = 70
        try:
            code = fn()
        finally:
            os._exit(code)
    return pid


def _wait(pid, timeout=60.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        time.sleep(0.005)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    raise AssertionError(f"process {pid} did not finish in {timeout} s")


def test_three_processes_on_one_store_exactly_one_runs_and_the_store_resumes(tmp_path, proc, law, whole):
    path, go = tmp_path / "s.jsonl", tmp_path / "go"

    def start():
        try:
            ilc.Experiment(law, proc, Driver(proc, serial=1, go=str(go)), store=path).run(20)
            return 0
        except ilc.StoreLockedError:
            return 3

    pids = [_child(start) for _ in range(3)]
    # the one holding the store waits for the rig; the other two must already have been refused
    codes, waiting = {}, list(pids)
    end = time.monotonic() + 60
    while len(codes) < 2 and time.monotonic() < end:
        for pid in list(waiting):
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                codes[pid] = os.waitstatus_to_exitcode(status)
                waiting.remove(pid)
        time.sleep(0.005)
    assert sorted(codes.values()) == [3, 3] and len(waiting) == 1
    go.touch()
    assert _wait(waiting[0]) == 0
    res = ilc.Experiment(law, proc, Driver(proc, serial=1), store=path).run(25)
    np.testing.assert_array_equal(res.rms, whole.rms[:25])
    assert [o.get("trial") for o in _lines(path)[1:]] == list(range(25))   # every trial once


def test_sigkill_at_random_moments_twenty_times_resumes_bit_for_bit(tmp_path, proc, law, whole):
    path, log = tmp_path / "s.jsonl", tmp_path / "ran.log"
    rng = np.random.default_rng(29)
    total, starts = 80, []

    def run():
        def note(k, rms, rt):
            with open(log, "a") as f:                       # the trials completed on the plant
                f.write(f"{k}\n")
        ilc.Experiment(law, proc, proc.plant, store=path).run(total, callback=note)
        return 0

    for _ in range(20):
        stored = len(read_store(path, ilc.Experiment(law, proc, proc.plant).identity())) if path.exists() else 0
        starts.append(stored)
        pid = _child(run)
        time.sleep(rng.uniform(0.0, 0.1))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    res = ilc.Experiment(law, proc, proc.plant, store=path).run(total)
    np.testing.assert_array_equal(res.rms, whole.rms[:total])
    np.testing.assert_array_equal(res.inputs, whole.inputs[:total])
    ran = [int(x) for x in log.read_text().split()] if log.exists() else []
    assert len(ran) == len(set(ran))                        # no trial run twice on the plant
    assert starts == sorted(starts) and len(set(starts)) >= 5   # the kills landed along the way


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_a_corrupted_store_gives_a_prefix_of_its_trials_or_a_store_error(stored, proc, law, tmp_path, data):
    """Whatever happens to the bytes, what is read back is trials as they were computed, in order (a
    prefix of them), or a typed store error; never an internal exception, never a trial edited."""
    raw = stored.read_bytes()
    kind = data.draw(st.sampled_from(["flip", "cut", "delete", "duplicate", "swap", "insert"]))
    lines = raw.splitlines(keepends=True)
    if kind == "flip":
        i = data.draw(st.integers(0, len(raw) - 1))
        raw = raw[:i] + bytes([raw[i] ^ (1 << data.draw(st.integers(0, 7)))]) + raw[i + 1:]
    elif kind == "cut":
        raw = raw[:data.draw(st.integers(0, len(raw)))]
    else:
        i = data.draw(st.integers(0, len(lines) - 1))
        j = data.draw(st.integers(0, len(lines) - 1))
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(j, lines[i])
        elif kind == "swap":
            lines[i], lines[j] = lines[j], lines[i]
        else:
            lines.insert(j, data.draw(st.sampled_from([b"null\n", b"{}\n", b"[1]\n", b"\xff\xfe\n", b"\n"])))
        raw = b"".join(lines)
    path = tmp_path / f"c{data.draw(st.integers(0, 10**9))}.jsonl"
    path.write_bytes(raw)
    original = [{k: v for k, v in o.items() if k != "sum"} for o in _lines(stored)[1:]]
    try:
        got = read_store(path, ilc.Experiment(law, proc, proc.plant).identity())
    except ilc.StoreError:
        return
    assert got == original[:len(got)]
