"""Plant construction (58) and input-delay augmentation, checked against python-control."""

import dataclasses

import control as ct
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.paper.cases import PLANT_DEN, PLANT_NUM


def _freq(sys, w):
    return np.array([sys(np.exp(1j * wk)) for wk in w]).reshape(len(w), -1)


def _poly_z_inv(coeffs, z):
    # sum_i c_i z^-i, evaluated directly: independent of any realisation.
    return sum(c * z ** (-i) for i, c in enumerate(coeffs))


def test_case_study_matrices_are_those_of_58():
    sys = ilc.plant_from_tf(PLANT_NUM, PLANT_DEN)
    np.testing.assert_array_equal(sys.A, [[1.607, 1.0], [-0.6086, 0.0]])
    np.testing.assert_array_equal(sys.B, [[1.2390], [-0.9282]])
    np.testing.assert_array_equal(sys.C, [[1.0, 0.0]])
    np.testing.assert_array_equal(sys.D, [[0.0]])
    assert sys.dt == 1


def test_case_study_matches_ct_tf_of_P():
    sys = ilc.plant_from_tf(PLANT_NUM, PLANT_DEN)
    tf = ct.tf([1.2390, -0.9282], [1, -1.607, 0.6086], 1)   # z-domain: (1.239 z - 0.9282)/(z^2 - ...)
    w = np.linspace(0.01, np.pi, 25)
    np.testing.assert_allclose(_freq(sys, w), _freq(tf, w), rtol=1e-12)
    z = np.exp(1j * w)
    direct = _poly_z_inv(PLANT_NUM, z) / _poly_z_inv(PLANT_DEN, z)
    np.testing.assert_allclose(_freq(sys, w)[:, 0], direct, rtol=1e-12)


def test_case_study_poles_and_dc_gain():
    sys = ilc.plant_from_tf(PLANT_NUM, PLANT_DEN)
    np.testing.assert_allclose(np.sort(sys.poles().real), [0.6111, 0.9959], atol=5e-5)
    # (1.2390 - 0.9282) / (1 - 1.607 + 0.6086) = 0.3108 / 0.0016
    assert ct.dcgain(sys) == pytest.approx(194.25, rel=1e-9)


def test_general_proper_tf_with_feedthrough_and_scaling():
    num, den = [0.5, 0.2, -0.1, 0.05], [2.0, -1.0, 0.3, -0.02]
    sys = ilc.plant_from_tf(num, den, dt=0.1)
    assert sys.dt == 0.1
    w = np.linspace(0.05, 3.0, 13)
    z = np.exp(1j * w)
    expected = _poly_z_inv(num, z) / _poly_z_inv(den, z)
    np.testing.assert_allclose(_freq(sys, w)[:, 0], expected, rtol=1e-12)


def test_accepts_a_discrete_transfer_function():
    tf = ct.tf([1.2390, -0.9282], [1, -1.607, 0.6086], 1)
    sys = ilc.plant_from_tf(tf)
    np.testing.assert_array_equal(sys.A, [[1.607, 1.0], [-0.6086, 0.0]])
    np.testing.assert_allclose(sys.B.ravel(), [1.2390, -0.9282])


@pytest.mark.parametrize("bad, exc, words", [
    (lambda: ilc.plant_from_tf(ct.tf([1], [1, 1])), ilc.NotDiscreteTimeError, "discrete"),
    (lambda: ilc.plant_from_tf([1, 1], [1, 0.5], dt=0), ilc.NotDiscreteTimeError, "dt"),
    (lambda: ilc.plant_from_tf([1, 1], [0, 1]), ValueError, "not proper"),
    (lambda: ilc.plant_from_tf(ct.tf([1, 0, 0], [1, 0.5], 1)), ValueError, "not proper"),
    (lambda: ilc.plant_from_tf([1, np.nan], [1, 0.5]), ValueError, "finite"),
    (lambda: ilc.plant_from_tf([1, 1]), TypeError, "den"),
    (lambda: ilc.plant_from_tf([[1, 1]], [1, 0.5]), ilc.DimensionError, "1-D"),
    (lambda: ilc.plant_from_tf([2.0], [1.0]), ValueError, "static"),
])
def test_plant_from_tf_rejects_bad_input(bad, exc, words):
    with pytest.raises(exc, match=words):
        bad()


@pytest.mark.parametrize("tau", [0, 1, 4, 10])
def test_delay_augmentation_is_z_to_the_minus_tau(tau):
    sys = ilc.plant_from_tf(PLANT_NUM, PLANT_DEN)
    delayed = ilc.add_input_delay(sys, tau)
    assert delayed.nstates == 2 + tau
    w = np.linspace(0.01, np.pi, 17)
    np.testing.assert_allclose(_freq(delayed, w)[:, 0],
                               np.exp(-1j * w * tau) * _freq(sys, w)[:, 0], rtol=1e-10)
    # and in the time domain: the impulse response is shifted by tau samples
    t = np.arange(40)
    y0 = ct.impulse_response(sys, t).outputs
    y1 = ct.impulse_response(delayed, t).outputs
    np.testing.assert_allclose(y1[tau:], y0[:40 - tau], atol=1e-12)
    np.testing.assert_array_equal(y1[:tau], 0.0)


def test_delay_augmentation_mimo_with_feedthrough():
    A = np.array([[0.5, 0.1], [0.0, 0.3]])
    B = np.array([[1.0, 0.0], [0.5, 1.0]])
    C = np.eye(2)
    D = np.array([[0.2, 0.0], [0.0, 0.1]])
    sys = ct.ss(A, B, C, D, 1)
    delayed = ilc.add_input_delay(sys, 3)
    w = np.linspace(0.1, 3.0, 7)
    for wk in w:
        np.testing.assert_allclose(delayed(np.exp(1j * wk)), np.exp(-3j * wk) * sys(np.exp(1j * wk)),
                                   rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("tau, exc", [(-1, ValueError), (2.5, TypeError), (True, TypeError), ("4", TypeError)])
def test_delay_rejects_bad_tau(tau, exc):
    sys = ilc.plant_from_tf(PLANT_NUM, PLANT_DEN)
    with pytest.raises(exc, match="tau"):
        ilc.add_input_delay(sys, tau)


def test_delay_rejects_continuous_time():
    with pytest.raises(ilc.NotDiscreteTimeError):
        ilc.add_input_delay(ct.ss([[-1]], [[1]], [[1]], [[0]]), 2)


def test_batch_process_is_validated_and_frozen():
    proc = ilc.cases.injection_molding(tau=4)
    assert proc.samples == 201 and proc.reference.shape == (201,)
    assert proc.delayed_plant.nstates == 6
    with pytest.raises(dataclasses.FrozenInstanceError):
        proc.tau = 3
    with pytest.raises(ValueError):
        proc.Bd[0, 0] = 2.0          # arrays are read-only too
    assert dataclasses.replace(proc, tau=10).tau == 10
    with pytest.raises(ilc.DimensionError, match=r"Bd: expected shape \(2, 'any'\), got \(1, 2\)"):
        dataclasses.replace(proc, Bd=[[1.0, 0.0]])
    with pytest.raises(ilc.DimensionError, match=r"reference: expected shape \(1, 201\)"):
        dataclasses.replace(proc, reference=np.zeros(150))
    with pytest.raises(ValueError, match="finite"):
        dataclasses.replace(proc, reference=np.full(201, np.nan))
    with pytest.raises(ValueError, match="tau"):
        dataclasses.replace(proc, tau=-2)
    with pytest.raises(ilc.NotDiscreteTimeError):
        dataclasses.replace(proc, plant=ct.ss(proc.A, proc.B, proc.C, 0))
    with pytest.raises(ValueError, match="strictly proper"):
        dataclasses.replace(proc, plant=ct.ss(proc.A, proc.B, proc.C, 1.0, 1))
    with pytest.raises(ilc.DimensionError, match="Fb"):
        dataclasses.replace(proc, uncertainty=ilc.NormBoundedUncertainty(np.eye(2), np.eye(2), np.ones((2, 2))))
    with pytest.raises(TypeError, match="uncertainty"):
        dataclasses.replace(proc, uncertainty="big")


def test_a_transfer_function_is_realised_as_plant_from_tf_does():
    import control as ct

    proc = ilc.cases.injection_molding(tau=4)
    tf = ct.tf([1.2390, -0.9282], [1, -1.607, 0.6086], dt=1)          # (58) as python-control users write it
    p2 = ilc.BatchProcess(plant=tf, Bd=proc.Bd, tau=4, alpha=proc.alpha, reference=proc.reference,
                          uncertainty=proc.uncertainty)
    ref = ilc.plant_from_tf(tf)
    for name in ("A", "B", "C"):
        np.testing.assert_array_equal(getattr(p2, name), getattr(ref, name))
        np.testing.assert_allclose(getattr(p2, name), getattr(proc, name), rtol=0, atol=0)   # the paper's (58)
    with pytest.raises(ilc.DimensionError, match="SISO"):
        ilc.BatchProcess(plant=ct.tf([[[1], [1]]], [[[1, -0.5], [1, -0.2]]], dt=1), Bd=proc.Bd, tau=4,
                         alpha=proc.alpha, reference=proc.reference)


@pytest.mark.parametrize("field", ["reference", "Bd"])
def test_complex_arrays_are_refused_not_cut_to_their_real_part(field):
    proc = ilc.cases.injection_molding(tau=4)
    kw = dict(plant=proc.plant, Bd=proc.Bd, tau=4, alpha=proc.alpha, reference=proc.reference)
    kw[field] = kw[field] + 1j
    with pytest.raises(TypeError, match=f"{field}: expected real numbers, got complex"):
        ilc.BatchProcess(**kw)


def test_a_complex_disturbance_is_refused():
    proc = ilc.cases.injection_molding(tau=4)
    with pytest.raises(TypeError, match="disturbance: expected real numbers"):
        ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "indirect")).run(2, disturbance=np.ones(proc.samples) * 1j)


# -- a plant of two functions (the Plant protocol) --------------------------------------------------

def _functions(proc, gain=1.0):
    state = {}

    def reset():
        state["x"] = np.zeros(proc.A.shape[0])
        return proc.C @ state["x"]

    def step(u):
        state["x"] = proc.A @ state["x"] + gain * (proc.B @ np.asarray(u, dtype=float))
        return proc.C @ state["x"]

    return reset, step


def test_a_plant_of_two_functions_runs_as_the_statespace_it_writes(tmp_path):
    proc = ilc.cases.injection_molding(tau=4)
    law = ilc.cases.paper_gains(2, "indirect")
    plant = ilc.plant_from_functions(*_functions(proc))
    assert isinstance(plant, ilc.Plant) and isinstance(proc.plant, ct.StateSpace)
    ours = ilc.Experiment(law, proc, plant).run(4)
    theirs = ilc.Experiment(law, proc, proc.plant).run(4)
    np.testing.assert_array_equal(ours.rms, theirs.rms)
    np.testing.assert_array_equal(ours.outputs, theirs.outputs)
    # its store: a plant rebuilt from the same functions resumes; another gain is another plant
    store = tmp_path / "f.jsonl"
    ilc.Experiment(law, proc, ilc.plant_from_functions(*_functions(proc)), store=store).run(2)
    resumed = ilc.Experiment(law, proc, ilc.plant_from_functions(*_functions(proc)), store=store).run(4)
    np.testing.assert_array_equal(resumed.rms, theirs.rms)
    with pytest.raises(ilc.StoreError, match="plant"):
        ilc.Experiment(law, proc, ilc.plant_from_functions(*_functions(proc, gain=1.01)), store=store).run(5)
    named = ilc.plant_from_functions(*_functions(proc, gain=1.01), fingerprint="rig 7")
    assert named.fingerprint() == "rig 7"


def test_a_plant_of_two_functions_refuses_what_is_not_one():
    with pytest.raises(TypeError, match="reset: expected a function, got int"):
        ilc.plant_from_functions(1, lambda u: u)
    with pytest.raises(TypeError, match="step: expected a function, got str"):
        ilc.plant_from_functions(lambda: 0.0, "step")
    with pytest.raises(TypeError, match="fingerprint: expected a string or None, got int"):
        ilc.plant_from_functions(lambda: 0.0, lambda u: u, fingerprint=3)
    assert not isinstance(object(), ilc.Plant)
