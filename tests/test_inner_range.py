"""design_inner_loop on a process whose delay is known only to a range: Theorem 1's gains re-tuned over the
range, certified by the LMIs at every delay.

The loops are checked against an interconnection built here with python-control: the plant behind a
register of the true delay (``ilc.add_input_delay``), the controller written out from its matrices with its
own register of the commands it issued, closed by ``control.feedback``.
"""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import pytest

import ilc_control as ilc


def _controller(process, law):
    """The observer-predictor controller ``y -> u`` as a python-control system: its state the observer's and
    the last ``tau_c`` commands it issued (``r_j = u(t - tau_c + j)``), which its matrices read."""
    c = law.controller(process)
    n, m, p = c.Ac.shape[0], process.n_inputs, process.n_outputs
    tau = (c.By.shape[1] - p) // m
    N = n + tau * m
    A, B = np.zeros((N, N)), np.zeros((N, p))
    A[:n, :n], A[:n, n:], B[:n] = c.Ac, c.By[:, p:], c.By[:, :p]
    for j in range(tau - 1):
        A[n + j * m:n + (j + 1) * m, n + (j + 1) * m:n + (j + 2) * m] = np.eye(m)
    A[N - m:, :n], A[N - m:, n:], B[N - m:] = c.Cc, c.Dy[:, p:], c.Dy[:, :p]     # the newest command: u(t)
    return ct.ss(A, B, np.hstack([c.Cc, c.Dy[:, p:]]), c.Dy[:, :p], dt=True)


def _loop_radius(process, law, d):
    plant = ilc.add_input_delay(process.plant, d)
    loop = ct.feedback(plant, _controller(process, law), sign=+1)
    return float(np.max(np.abs(loop.poles())))


@pytest.fixture(scope="module")
def proc4():
    return dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6))


@pytest.fixture(scope="module")
def ranged(proc4):
    return ilc.design_inner_loop(proc4, radius=0.0)


def test_theorem1_alone_is_unstable_one_sample_off(proc4):
    nominal = ilc.design_inner_loop(dataclasses.replace(proc4, tau_range=None), radius=0.0)
    radii = {d: _loop_radius(proc4, nominal.law, d) for d in proc4.delays}
    assert radii[4] < 1 and radii[3] > 1.3 and radii[5] > 1.2 and radii[6] > 1.2
    cert = ilc.certify(proc4, nominal.law, radius=0.0, part="inner", search=False)
    assert not cert.certified and sorted(d for d, v in cert.delays.items() if not v.certified) == [3, 5, 6]
    # each delay's stability measure is its loop's spectral radius, the law's own delay too (without the
    # search for a destabilising Delta, which alone once set it)
    for d in proc4.delays:
        assert cert.delays[d].rho == pytest.approx(radii[d], abs=1e-7), d


def test_the_range_design_is_stable_at_every_delay(proc4, ranged):
    law = ranged.law
    assert law.tau == 4 and law.structure == "predictor" and "3..6" in law.source
    for d in proc4.delays:
        rho = _loop_radius(proc4, law, d)
        assert rho == pytest.approx(ranged.measures[f"spectral_radius_delay_{d}"], abs=1e-7)
        assert rho < 0.9
    assert ranged.spectral_radius == pytest.approx(max(_loop_radius(proc4, law, d) for d in proc4.delays), abs=1e-7)
    assert ranged.theorem1_spectral_radius > 1.3          # where it started


def test_the_range_design_is_certified_by_its_lmis_and_by_certify(proc4, ranged):
    assert ranged.certificate.holds and all(ranged.checks.values())
    assert "every delay 3..6" in ranged.lmi and "each its own Lyapunov matrix" in ranged.lmi
    cert = ilc.certify(proc4, ranged, radius=0.0, part="inner")       # with the search for a witness
    assert cert.certified and set(cert.delays) == {3, 4, 5, 6} and cert.destabilising is None


def test_a_range_design_at_a_radius(proc4):
    wide = dataclasses.replace(proc4, delay_varies="trial")
    d = ilc.design_inner_loop(wide, radius=0.1)
    assert d.radius == 0.1 and "radius 0.1" in d.law.source
    cert = ilc.certify(wide, d, radius=0.1, part="inner")
    assert cert.certified and cert.destabilising is None
    for delay in wide.delays:
        assert _loop_radius(wide, d.law, delay) < 1


def test_a_delay_moving_within_the_trial_gets_one_lyapunov_matrix(proc4):
    moving = dataclasses.replace(proc4, delay_varies="sample")
    d = ilc.design_inner_loop(moving, radius=0.0)
    assert "one Lyapunov matrix" in d.lmi and d.certificate.holds
    assert ilc.certify(moving, d, radius=0.0, part="inner").certified
    for delay in moving.delays:
        assert _loop_radius(moving, d.law, delay) < 1


def test_a_nominal_design_that_covers_the_range_is_kept(proc4):
    # a one-delay "range" is the nominal design itself
    one = dataclasses.replace(proc4, tau_range=(4, 4))
    a = ilc.design_inner_loop(one, radius=0.0)
    b = ilc.design_inner_loop(dataclasses.replace(proc4, tau_range=None), radius=0.0)
    np.testing.assert_allclose(a.law.K2, b.law.K2, rtol=1e-9)
    assert a.gamma is not None and "Theorem 1" in a.lmi


def test_a_radius_the_lmis_do_not_certify_over_the_range_is_refused_naming_delays(proc4):
    # Theorem 1 solves at radius 0.3 at the nominal delay; over 3..6 the gains found are stable at
    # Delta = 0 and +-0.3 I, but some delay's robust-stability LMI has no solution there
    with pytest.raises(ilc.InfeasibleDesignError, match=r"3\.\.6 .*no solution at the delays \[\d") as info:
        ilc.design_inner_loop(proc4, radius=0.3)
    assert info.value.status == ilc.Status.RANGE_NOT_COVERED


def test_the_range_learning_design_takes_the_range_inner_loop(proc4, ranged):
    rd = ilc.design_over_delays(proc4, ranged)
    assert rd.certificate.certified and rd.law.filtered
    loop = ilc.ILCLoop(proc4, rd)
    for d in proc4.delays:
        rms = loop.run(31, delay=d, keep="rms").rms
        assert rms[30] < 0.05 * rms[0] and max(rms[1:]) <= rms[0]


def test_a_solver_breakdown_is_retried_balanced_then_said_as_a_breakdown(proc4, monkeypatch):
    # the vertex LMIs broken down once (a stand-in raising as CVXOPT's 'unknown' does): retried in balanced
    # coordinates, where they solve; twice: in Lyapunov coordinates; broken down every time: a
    # NumericalFailureError, never "infeasible"
    import ilc_control.design.inner_range as ir

    from breakdowns import breaking

    real, calls = ir.switched_stability_lmi, []
    monkeypatch.setattr(ir, "switched_stability_lmi", breaking(real, calls, 1))
    d = ilc.design_inner_loop(proc4, radius=0.0)
    assert d.certificate.holds and len(calls) == 2
    assert not np.allclose(calls[1][0].A, calls[0][0].A)          # the retry ran on the balanced loops
    calls.clear()
    monkeypatch.setattr(ir, "switched_stability_lmi", breaking(real, calls, 2))
    d = ilc.design_inner_loop(proc4, radius=0.0)
    assert d.certificate.holds and len(calls) == 3
    # the second retry ran in Lyapunov coordinates, where every vertex's A is a contraction
    assert all(np.linalg.norm(loop.A, 2) < 1 for loop in calls[2])
    assert not all(np.linalg.norm(loop.A, 2) < 1 for loop in calls[0])
    calls.clear()
    monkeypatch.setattr(ir, "switched_stability_lmi", breaking(real, calls, 3))
    with pytest.raises(ilc.NumericalFailureError):
        ilc.design_inner_loop(proc4, radius=0.0)
