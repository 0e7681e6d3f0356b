import dataclasses

import numpy as np
import pytest

import ilc_control as ilc


@pytest.mark.parametrize("case", [1, 2, 3])
@pytest.mark.parametrize("law", ["indirect", "direct"])
def test_paper_gains_fit_the_process(case, law):
    g = ilc.cases.paper_gains(case, law)
    g.check(ilc.cases.injection_molding())
    assert "Section 5" in g.source and f"Case {case}" in g.source


def test_some_published_numbers():
    g = ilc.cases.paper_gains(3, "direct")
    np.testing.assert_array_equal(g.Kd1, [[-1.3507, -0.8744]])
    np.testing.assert_array_equal(g.Ld, [[0.7617], [-0.6018]])
    assert ilc.cases.paper_gains(2, "indirect").K3[0, 0] == 0.2799
    assert ilc.cases.PAPER_LEVELS[3]["gamma"] == 32.1822


def test_bad_case_or_law():
    with pytest.raises(ValueError, match="case"):
        ilc.cases.paper_gains(4, "direct")
    with pytest.raises(ValueError, match="law"):
        ilc.cases.paper_gains(1, "sideways")


def test_gain_shapes_are_checked():
    proc = ilc.cases.injection_molding()
    g = ilc.IndirectGains(L=[1, 2, 3], K1=1, K2=[1, 2], K3=1, K4=1)
    with pytest.raises(ilc.DimensionError, match=r"L: expected shape \(2, 1\) for this process, got \(3, 1\)"):
        ilc.ILCLoop(proc, g)
    with pytest.raises(ValueError, match="finite"):
        ilc.DirectGains(Ld=[1, np.nan], Kd1=[1, 2], Kd2=1, Kd3=1)


# --- the 2 x 2 batch reactor: a coupled process beyond the paper's single loop ---------------------

def test_batch_reactor_is_its_source_sampled():
    import scipy.linalg

    A, B = np.array(ilc.cases.REACTOR_A), np.array(ilc.cases.REACTOR_B)
    # the stable poles of the continuous reactor are the two that Kautsky, Nichols and Van Dooren's
    # example keeps in place (-5.0566, -8.6659); two modes are unstable
    ev = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(ev[:2], [-8.6659, -5.0566], atol=1e-4)
    assert ev[2] > 0 and ev[3] > 0
    proc = ilc.cases.batch_reactor()
    assert (proc.n_states, proc.n_inputs, proc.n_outputs, proc.tau, proc.alpha, proc.radius) == (4, 2, 2, 2, 100, 0.3)
    # zero-order hold at Ts = 0.1 by the exponential of [[A, B], [0, 0]] Ts (Van Loan), not python-control's
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((2, 6))]]) * 0.1)
    np.testing.assert_allclose(proc.A, E[:4, :4], rtol=1e-12)
    np.testing.assert_allclose(proc.B, E[:4, 4:], rtol=1e-12, atol=1e-15)
    assert proc.plant.dt == 0.1 and np.max(np.abs(np.linalg.eigvals(proc.A))) == pytest.approx(np.exp(0.1 * ev[3]))
    t = np.arange(101)
    np.testing.assert_allclose(proc.reference, [1 - np.cos(np.pi * t / 100), np.sin(np.pi * t / 100)], atol=1e-15)
    np.testing.assert_allclose(proc.uncertainty.perturbation(0.3)[0], 0.015 * proc.A)     # +-1.5 % of A
    with pytest.raises(ValueError, match="Ts"):
        ilc.cases.batch_reactor(Ts=0)


@pytest.fixture(scope="module")
def reactor_designs():
    proc = ilc.cases.batch_reactor(tau=2)
    inner = ilc.design_inner_loop(proc)
    return proc, inner, ilc.design_indirect_ilc(proc, inner, disturbance="repetitive"), \
        ilc.design_direct_ilc(proc, disturbance="repetitive")


def test_batch_reactor_designs_certify_and_learn(reactor_designs):
    from ilc_control.analysis import hinf_norm

    proc, inner, pd, direct = reactor_designs
    assert inner.valid and inner.law.K1.shape == (2, 2) and inner.law.L.shape == (4, 2)
    # the certificate is the loop that runs, with its delay, at the process's radius
    for design in (pd, direct):
        cert = ilc.certify(proc, design)
        assert design.valid and cert.certified and cert.radius == 0.3
    # the certified loop (d -> e_r, one input, two outputs): a dense frequency sweep below its
    # H-infinity norm, below the certified level gamma
    cl = inner.closed_loop
    w = np.linspace(0, np.pi, 8001)
    resp = cl(np.exp(1j * w))                         # (2 outputs, 1 input, frequencies)
    sweep = np.sqrt((np.abs(resp) ** 2).sum(axis=(0, 1))).max()
    assert (cl.ninputs, cl.noutputs) == (1, 2)
    assert sweep <= hinf_norm(cl) * (1 + 1e-6) <= inner.gamma
    # at both vertices of the uncertainty, held on every trial, both laws learn: the error RMS falls
    for loop in (ilc.ILCLoop(proc, pd), ilc.DirectILCLoop(proc, direct, feedback_trial0=True)):
        for kappa in (-0.3, 0.3):
            rms = loop.run(30, uncertainty="fixed", kappa=kappa, disturbance="repetitive").rms
            assert rms[-1] < 0.5 * rms[0], (loop, kappa, rms[[0, -1]])


def test_batch_reactor_map_at_one_delay_from_the_powers_is_the_impulse_recursion(reactor_designs):
    # setpoint_map at one delay from the loop's powers, with blocks of two outputs by two set-points along
    # each diagonal, against the impulse recursion it runs for a (constant) per-sample sequence
    from ilc_control.analysis.delay import setpoint_map

    proc, inner = reactor_designs[:2]
    wide = dataclasses.replace(proc, tau_range=(1, 4))
    for d in (1, 2, 4):
        a, b = setpoint_map(wide, inner.law, d), setpoint_map(wide, inner.law, np.full(proc.samples, d))
        assert a.shape == (2 * proc.samples, 2 * proc.samples)
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)) and np.array_equal(a == 0, b == 0), d


def test_batch_reactor_lifted_map_is_the_simulated_trial_to_trial_map(reactor_designs):
    # p = 2: the block Toeplitz map, samples stacked one after the other, on the delay-free model
    proc, _, pd, _ = reactor_designs
    res = ilc.ILCLoop(proc, pd).run(trials=3, uncertainty="fixed", kappa=0.2, model="delay_free")
    G = ilc.lifted_map(proc, pd, 0.2)
    assert G.shape == (2 * 101, 2 * 101)
    e1, e2 = res.errors[1].T.ravel(), res.errors[2].T.ravel()
    np.testing.assert_allclose(G @ e1, e2, atol=1e-9 * np.abs(e2).max())
    rho, norm = ilc.finite_trial_convergence(proc, pd, 0.2)
    assert rho == pytest.approx(np.max(np.abs(np.linalg.eigvals(ilc.repetitive_form(proc, pd, 0.2).D))))
