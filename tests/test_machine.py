"""The learning over OPC UA against a simulated injection-molding machine (asyncua on the loopback).

The reference is the sample-level Experiment on the same plant (python-control's StateSpace behind the
same delay): the machine's controller runs the exported code's description, the cell computer learns
from the traces, and the RMS, outputs and commands must be the sample-level run's to 1e-10.
"""

import os
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.deploy.machine import SimulatedMachine, free_address
from ilc_control.deploy.opcua import OpcUaPlant

LIMITS = dict(u_min=-50.0, u_max=50.0)


@pytest.fixture(scope="module")
def machine(proc, law):
    with SimulatedMachine(proc, law, **LIMITS) as m:
        yield m


@pytest.fixture(scope="module")
def whole(proc, law):
    return ilc.Experiment(law, proc, proc.plant, **LIMITS).run(10)


def test_learning_over_opc_ua_is_the_sample_level_experiment(machine, proc, law, whole):
    plant = OpcUaPlant(machine.address)
    try:
        before = machine.cycles
        res = ilc.Experiment(law, proc, plant, **LIMITS).run(10)
    finally:
        plant.close()
    assert res.status == "ok" and machine.cycles == before + 10
    np.testing.assert_allclose(res.rms, whole.rms, rtol=1e-10)
    np.testing.assert_allclose(res.outputs, whole.outputs, rtol=1e-10, atol=1e-10 * np.max(np.abs(whole.outputs)))
    np.testing.assert_allclose(res.inputs, whole.inputs, rtol=1e-10, atol=1e-10 * np.max(np.abs(whole.inputs)))
    assert res.rms[-1] < 0.05 * res.rms[0]                  # it learns


def test_the_direct_law_learns_over_opc_ua_as_in_process(proc):
    # its learning reads the machine's commands and predicted states (FeedforwardProfile in, PredictedTrace out)
    law = ilc.cases.paper_gains(1, "direct")
    with SimulatedMachine(proc, law, **LIMITS) as m:
        plant = OpcUaPlant(m.address)
        try:
            res = ilc.Experiment(law, proc, plant, feedback_trial0=True, **LIMITS).run(8)
        finally:
            plant.close()
    here = ilc.Experiment(law, proc, proc.plant, feedback_trial0=True, **LIMITS).run(8)
    assert res.status == "ok"
    np.testing.assert_allclose(res.rms, here.rms, rtol=1e-10)
    np.testing.assert_allclose(res.inputs, here.inputs, rtol=1e-10, atol=1e-10 * np.max(np.abs(here.inputs)))


def test_a_machine_running_another_law_is_refused_not_learnt_on(machine, proc):
    other = ilc.cases.paper_gains(2, "indirect")
    plant = OpcUaPlant(machine.address)
    try:
        with pytest.warns(RuntimeWarning, match="trial 1 aborted.*issued other commands than this law's"):
            res = ilc.Experiment(other, proc, plant, **LIMITS).run(3)
    finally:
        plant.close()
    assert res.rms.shape == (1,)        # trial 0 sends a zero profile: the laws agree on zeros there


def test_bad_machines_and_plants_are_clear_errors(proc, law):
    with pytest.raises(ValueError, match="address: expected an OPC UA address 'opc.tcp://host:port/...'"):
        OpcUaPlant("http://127.0.0.1:4840")
    with pytest.raises(ValueError, match=r"nodes: unknown role\(s\) \['pressure'\]"):
        OpcUaPlant("opc.tcp://127.0.0.1:4840/", nodes={"pressure": "Druck"})
    plant = OpcUaPlant("opc.tcp://127.0.0.1:4840/")
    with pytest.raises(ValueError, match="noise: not for a cycle-level plant"):
        ilc.Experiment(law, proc, plant, noise=0.1)
    # nobody at the address: the trial is aborted with what happened, nothing hangs
    dead = OpcUaPlant(free_address(), timeout=2.0)
    with pytest.warns(RuntimeWarning, match="trial 0 aborted.*cannot connect"):
        ex = ilc.Experiment(law, proc, dead)
        with pytest.raises(ValueError, match="no trial has completed yet"):
            ex.run(2)


def _serve(address, *extra):
    """``ilc-control machine`` in its own process, once it says where it serves."""
    server = subprocess.Popen([sys.executable, "-m", "ilc_control", "machine", "--address", address,
                               "--u-limit", "50", *extra], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    line = server.stdout.readline()
    assert line.startswith(f"simulated machine at {address}"), line
    return server


def test_a_machine_killed_mid_cycle_resumes_from_the_store(tmp_path, proc, law, whole, machine):
    address, store = free_address(), tmp_path / "run.jsonl"
    server = _serve(address, "--cycle-time", "0.4")
    try:
        def kill_at_three(k, rms, rt):
            if k == 3:                                      # killed half-way through cycle 4 (0.4 s each)
                threading.Timer(0.2, os.kill, (server.pid, signal.SIGKILL)).start()

        plant = OpcUaPlant(address, timeout=3.0)
        with pytest.warns(RuntimeWarning, match="trial 4 aborted.*OpcUaPlant: a cycle on .* failed twice"):
            first = ilc.Experiment(law, proc, plant, store=store, **LIMITS).run(10, callback=kill_at_three)
        plant.close()
        assert first.rms.shape == (4,) and server.wait(10) == -signal.SIGKILL
        server = _serve(address)                            # the machine back, at its address
        plant = OpcUaPlant(address, timeout=3.0)
        again = ilc.Experiment(law, proc, plant, store=store, **LIMITS).run(10)
        plant.close()
    finally:
        server.kill()
        server.wait(10)
    np.testing.assert_array_equal(again.rms[:4], first.rms)     # read back, not run again
    np.testing.assert_allclose(again.rms, whole.rms, rtol=1e-10)
    plant = OpcUaPlant(machine.address)                         # a run of 10 cycles never interrupted
    try:
        never = ilc.Experiment(law, proc, plant, **LIMITS).run(10)
    finally:
        plant.close()
    np.testing.assert_array_equal(again.rms, never.rms)         # bit for bit
    np.testing.assert_array_equal(again.inputs, never.inputs)


def test_the_command_line_runs_a_saved_law_against_the_machine(tmp_path, machine, law):
    (tmp_path / "law.json").write_text(__import__("json").dumps(law.to_dict()))
    out = subprocess.run([sys.executable, "-m", "ilc_control", "run", "--address", machine.address, "--law",
                          str(tmp_path / "law.json"), "--trials", "4", "--u-limit", "50", "--store",
                          str(tmp_path / "run.jsonl"), "--out", str(tmp_path / "out"), "--no-progress"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "cycle 0: RMS 247.9" in out.stdout and "over 4 cycle(s); ok" in out.stdout
    assert (tmp_path / "out" / "run.png").stat().st_size > 10_000
    assert len((tmp_path / "run.jsonl").read_text().splitlines()) == 5
