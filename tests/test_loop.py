"""The ILC loops: the paper's Case 1 claim, ERRATA B4, and the kernel against python-control."""

import dataclasses
import subprocess
import sys

import control as ct
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.sim.engine import simulate_indirect

from reference_loops import run_trial


@pytest.fixture(scope="module")
def proc():
    return ilc.cases.injection_molding(tau=4)


def test_case1_claim_with_the_papers_gains(proc):
    # Section 5: indirect "very close to perfect tracking after 3 trials", direct "needs 6";
    # threshold 0.1 % of the reference level (300), trial 0 is the zero set-point / input trial.
    ind = ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "indirect")).run(trials=10)
    dr = ilc.DirectILCLoop(proc, ilc.cases.paper_gains(1, "direct")).run(trials=10)
    assert proc.reference_level == 300.0
    assert ind.trials_to(1e-3, relative=True) == 3
    assert dr.trials_to(1e-3, relative=True) == 6
    assert ind.trials_to(0.3, sustained=True) == 3 and dr.trials_to(0.3, sustained=True) == 6
    # trial 0: zero output, so its RMS is that of the reference itself
    assert ind.rms[0] == pytest.approx(ilc.metrics.rms(proc.reference[None])[0], rel=1e-12)
    assert np.all(np.diff(ind.rms) < 0) and np.all(np.diff(dr.rms) < 0)


@pytest.mark.parametrize("tau", [4, 10])
@pytest.mark.parametrize("law", ["indirect", "direct"])
def test_nominal_causal_loop_equals_delay_free_model(tau, law):
    # ERRATA B4, first half: without uncertainty the predictor is exact.
    p = ilc.cases.injection_molding(tau=tau)
    loop = (ilc.ILCLoop if law == "indirect" else ilc.DirectILCLoop)(p, ilc.cases.paper_gains(1, law))
    a = loop.run(trials=12)
    b = loop.run(trials=12, model="delay_free")
    np.testing.assert_allclose(a.outputs, b.outputs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.inputs, b.inputs, rtol=0, atol=1e-9)


@pytest.mark.parametrize("tau", [4, 10])
def test_with_uncertainty_the_delay_matters(tau):
    # ERRATA B4, second half: the predictor uses the nominal model, so the loops part.
    p = ilc.cases.injection_molding(tau=tau)
    loop = ilc.ILCLoop(p, ilc.cases.paper_gains(2, "indirect"))
    a = loop.run(trials=10, uncertainty="repeated", seed=5)
    b = loop.run(trials=10, uncertainty="repeated", seed=5, model="delay_free")
    np.testing.assert_array_equal(a.kappa, b.kappa)
    assert np.max(np.abs(a.outputs - b.outputs)) > 1.0


def test_kernel_against_forced_response_of_the_nominal_closed_loop(proc):
    # Nominal Case 2 with its repetitive disturbance: every trial of the kernel must be the
    # LTI closed loop (closedloop.py) driven by that trial's set-point, as ct.forced_response says.
    gains = ilc.cases.paper_gains(2, "indirect")
    res = ilc.ILCLoop(proc, gains).run(trials=4, disturbance="repetitive")
    tau, T = proc.tau, proc.samples
    cl = ilc.inner_closed_loop(proc, gains)
    d = 10 * np.sin(np.arange(T))
    for k in range(4):
        w = np.zeros(T + tau)
        w[:T] = res.setpoints[k]                       # command at t = j - tau reads y_r(j)
        dist = np.concatenate([np.zeros(tau), d])
        out = ct.forced_response(cl, np.arange(T + tau), np.vstack([w, dist])).outputs
        np.testing.assert_allclose(res.outputs[k], out[0, tau:], atol=1e-9)
        np.testing.assert_allclose(res.inputs[k], out[1, tau:], atol=1e-9)
    # and the delay-free model (11) as a StateSpace, against the kernel's delay_free mode
    dfree = ilc.ILCLoop(proc, gains).run(trials=3, disturbance="repetitive", model="delay_free")
    cl11 = ilc.inner_closed_loop(proc, gains, model="delay_free")
    for k in range(3):
        out = ct.forced_response(cl11, np.arange(T), np.vstack([dfree.setpoints[k], d])).outputs
        np.testing.assert_allclose(dfree.outputs[k], out[0], atol=1e-9)
        np.testing.assert_allclose(dfree.inputs[k], out[1], atol=1e-9)


@pytest.mark.parametrize("tau", [4, 10])
def test_kernel_against_nlsys_of_a_time_varying_realisation(tau):
    p = ilc.cases.injection_molding(tau=tau)
    gains = ilc.cases.paper_gains(2, "indirect")
    res = ilc.ILCLoop(p, gains).run(trials=3, uncertainty="repeated", disturbance="repetitive", seed=11)
    kappa = res.kappa[0, 0]
    d = 10 * np.sin(np.arange(p.samples))[None]
    Kp = gains.K2 - gains.K1 @ p.C
    for k in (0, 2):
        w = gains.K1 @ res.setpoints[k][None]
        y, u, _ = run_trial(p, gains.L, Kp, kappa, w, d)
        np.testing.assert_allclose(res.outputs[k], y[0], atol=1e-9)
        np.testing.assert_allclose(res.inputs[k], u[0], atol=1e-9)


def test_direct_kernel_against_nlsys_trial_by_trial(proc):
    # Law (60) rebuilt from the reference loop: trial k+1 is u = w + Kd1 x_p with the
    # feed-forward w made of trial k's command, prediction and error.
    g = ilc.cases.paper_gains(2, "direct")
    res = ilc.DirectILCLoop(proc, g).run(trials=3, uncertainty="fresh", disturbance="nonrepetitive", seed=2)
    tau, T = proc.tau, proc.samples
    dist = ilc.signals.make_disturbance("nonrepetitive", samples=T)
    rng = np.random.default_rng(2)
    kap = proc.uncertainty.realise("fresh", trials=3, samples=T, rng=rng)[0]
    d_all = dist.realise(trials=3, rng=rng)[0]
    np.testing.assert_array_equal(kap, res.kappa[0])
    u_cmd = np.zeros((1, T))
    y, u, xp = run_trial(proc, g.Ld, np.zeros((1, 2)), kap[0], u_cmd, d_all[0])
    np.testing.assert_allclose(res.outputs[0], y[0], atol=1e-9)
    for k in (1, 2):
        e = proc.reference - y[0]
        e_next = np.append(e[1:], e[-1])
        j = np.arange(T)  # command issued at j - tau uses e_k(j) and e_k(j + 1)
        w = u_cmd - g.Kd1 @ xp + g.Kd2 @ e[None, j] + g.Kd3 @ (e_next - e)[None, j]
        y, u, xp = run_trial(proc, g.Ld, g.Kd1, kap[k], w, d_all[k])
        u_cmd = w + g.Kd1 @ xp
        np.testing.assert_allclose(res.outputs[k], y[0], atol=1e-8 * np.abs(y).max())
        np.testing.assert_allclose(res.inputs[k], u[0], atol=1e-8 * np.abs(u).max())


def test_direct_closed_loop_is_the_reference_loop_when_nominal(proc):
    g = ilc.cases.paper_gains(1, "direct")
    cl = ilc.DirectILCLoop(proc, g).closed_loop()
    T, tau = proc.samples, proc.tau
    w = np.sin(0.1 * np.arange(T))[None]
    y, u, _ = run_trial(proc, g.Ld, g.Kd1, np.zeros(T), w, np.zeros((1, T)))
    wf = np.concatenate([w[0], np.zeros(tau)])
    out = ct.forced_response(cl, np.arange(T + tau), np.vstack([wf, np.zeros(T + tau)])).outputs
    np.testing.assert_allclose(out[0, tau:], y[0], atol=1e-10)


def test_same_seed_same_trials(proc):
    loop = ilc.ILCLoop(proc, ilc.cases.paper_gains(3, "indirect"))
    a = loop.run(trials=4, uncertainty="fresh", disturbance="nonrepetitive", seed=7)
    b = loop.run(trials=4, uncertainty="fresh", disturbance="nonrepetitive", seed=7)
    c = loop.run(trials=4, uncertainty="fresh", disturbance="nonrepetitive", seed=8)
    np.testing.assert_array_equal(a.outputs, b.outputs)
    assert not np.allclose(a.outputs, c.outputs)
    g = np.random.default_rng(7)
    np.testing.assert_array_equal(
        loop.run(trials=4, uncertainty="fresh", disturbance="nonrepetitive", seed=g).outputs, a.outputs)


def test_realisations_add_a_leading_axis_and_match_single_runs(proc):
    gains = ilc.cases.paper_gains(2, "indirect")
    res = ilc.ILCLoop(proc, gains).run(trials=5, uncertainty="repeated", realisations=6, seed=0)
    assert res.outputs.shape == (6, 5, 201) and res.setpoints.shape == (6, 5, 201)
    assert res.rms.shape == (6, 5) and res.kappa.shape == (6, 1, 201)
    assert res.trials_to(1e9, each=True) == [0] * 6 and res.trials_to(1e9) == 0
    # one convention: None for never, the mean RMS by default, each realisation on request
    thr = float(np.median(res.rms[:, -1]))
    each = res.trials_to(thr, each=True)
    assert None in each and any(k is not None for k in each)
    assert each == [next((k for k in range(5) if row[k] < thr), None) for row in res.rms]
    mean = res.rms.mean(axis=0)
    assert res.trials_to(thr) == next((k for k in range(5) if mean[k] < thr), None)
    assert res.trials_to(1e-12) is None and res.trials_to(1e-12, each=True) == [None] * 6
    d = np.zeros((1, 1, 1, 201))
    for i in (0, 3, 5):
        y, _, _ = simulate_indirect(proc, gains, res.kappa[i:i + 1], d, 5)
        np.testing.assert_array_equal(y[0, :, 0], res.outputs[i])
    one = ilc.ILCLoop(proc, gains).run(trials=5, realisations=1)
    assert one.outputs.shape == (1, 5, 201)


def test_fixed_kappa_and_labels(proc):
    res = ilc.ILCLoop(proc, ilc.cases.paper_gains(2, "indirect")).run(trials=2, uncertainty="fixed", kappa=-0.2)
    assert np.all(res.kappa == -0.2) and res.uncertainty == "fixed (kappa=-0.2)"
    assert res.disturbance == "none" and res.model == "causal" and res.law == "indirect"


def test_response_is_time_response_data(proc):
    res = ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "indirect")).run(trials=4)
    r = res.response(3)
    assert isinstance(r, ct.TimeResponseData)
    np.testing.assert_array_equal(r.time, np.arange(201))
    np.testing.assert_array_equal(r.outputs, res.outputs[3])
    np.testing.assert_array_equal(r.inputs, res.inputs[3])
    with pytest.raises(IndexError):
        res.response(4)
    multi = ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "indirect")).run(trials=2, realisations=2)
    np.testing.assert_array_equal(multi.response(1, realisation=1).outputs, multi.outputs[1, 1])


def test_plots_return_a_control_plot_as_python_control_does(proc):
    import control as ct
    import matplotlib
    matplotlib.use("Agg")
    from ilc_control.plot import plot_rms, plot_trials
    res = ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "indirect")).run(trials=4)
    cplt = res.plot()
    # the same return type as python-control's own plots
    assert type(cplt) is type(ct.step_response(ct.tf([1], [1, 1])).plot())
    assert cplt.axes.shape == (1, 2) and len(cplt.lines[0, 1]) == 5   # reference + trials 0-3
    assert cplt.figure is cplt.axes[0, 0].figure
    for one in (plot_rms(res), plot_trials(res)):
        assert isinstance(one, ct.ControlPlot) and one.axes.shape == (1, 1)
    multi = ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "indirect")).run(trials=3, realisations=3)
    assert isinstance(multi.plot(), ct.ControlPlot)


@pytest.mark.parametrize("kwargs, exc, words", [
    (dict(trials=0), ValueError, "trials"),
    (dict(trials=2.0), TypeError, "trials"),
    (dict(trials=3, uncertainty="often"), ValueError, "uncertainty: expected one of"),
    (dict(trials=3, model="magic"), ValueError, "model: expected one of"),
    (dict(trials=3, disturbance="gusty"), ValueError, "disturbance: expected one of"),
    (dict(trials=3, disturbance=np.zeros(10)), ilc.DimensionError, r"\(1, 201\)"),
    (dict(trials=3, disturbance=np.full(201, np.nan)), ValueError, "finite"),
    (dict(trials=3, realisations=0), ValueError, "realisations"),
    (dict(trials=3, seed="abc"), TypeError, "seed"),
    (dict(trials=3, uncertainty="fixed"), ValueError, "kappa"),
    (dict(trials=3, speed=2), TypeError, "speed"),
])
def test_run_rejects_bad_input(proc, kwargs, exc, words):
    loop = ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "indirect"))
    with pytest.raises(exc, match=words):
        loop.run(**kwargs)


def test_loop_rejects_bad_construction(proc):
    with pytest.raises(TypeError, match="IndirectLaw"):
        ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "direct"))
    with pytest.raises(TypeError, match="BatchProcess"):
        ilc.DirectILCLoop("plant", ilc.cases.paper_gains(1, "direct"))
    nominal = dataclasses.replace(proc, uncertainty=None)
    with pytest.raises(ValueError, match="no uncertainty description"):
        ilc.ILCLoop(nominal, ilc.cases.paper_gains(1, "indirect")).run(trials=2, uncertainty="fresh")


def _loaded_after(code):
    probe = code + "; import sys; print(*[m in sys.modules for m in ('picos', 'matplotlib', 'control')])"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return out.stdout.split()


def test_figures_say_quantities_and_units_and_count_trials_in_integers(proc):
    import matplotlib
    matplotlib.use("Agg")
    res = ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "indirect")).run(trials=5)
    ax_rms, ax_y = res.plot(unit="bar").axes[0]
    assert ax_rms.get_ylabel() == "RMS tracking error [bar]" and "(57)" not in ax_rms.get_ylabel()
    assert ax_y.get_ylabel() == "output y [bar]" and ax_y.get_xlabel().startswith("sample t")
    ax_rms.figure.canvas.draw()
    ticks = [t for t in ax_rms.get_xticks() if ax_rms.get_xlim()[0] <= t <= ax_rms.get_xlim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)      # no trial 2.5


def test_import_does_not_load_picos_or_matplotlib():
    assert _loaded_after("import ilc_control") == ["False", "False", "False"]
    # simulating needs python-control (which loads matplotlib itself), never PICOS
    run = ("import ilc_control as ilc; p = ilc.cases.injection_molding();"
           " ilc.ILCLoop(p, ilc.cases.paper_gains(1, 'indirect')).run(trials=2)")
    assert _loaded_after(run)[0] == "False"


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'ILCloop'"):
        ilc.ILCloop


def test_direct_law_trial_0_with_its_feedback_term(proc):
    # Trial 0 of law (60) is the open-loop uncertain plant: at kappa = +0.5 (a pole at 1.15) it explodes.
    # With the feedback term from trial 0 it is the within-trial closed loop, and later trials follow the law.
    g = ilc.cases.paper_gains(1, "direct")
    dA, dB = proc.uncertainty.perturbation(0.5)
    assert np.max(np.abs(np.linalg.eigvals(proc.A + dA))) == pytest.approx(1.15, abs=0.01)
    run = dict(uncertainty="fixed", kappa=0.5, disturbance="repetitive")
    with pytest.warns(ilc.DivergenceWarning, match="non-finite|up to"):     # trial 1 has not recovered yet
        open_loop = ilc.DirectILCLoop(proc, g).run(trials=2, **run)
    fed = ilc.DirectILCLoop(proc, g, feedback_trial0=True).run(trials=2, **run)
    assert open_loop.rms[0] > 1e10 and fed.rms[0] < 1e3
    # trial 0 with feedback is the within-trial loop of the law driven by d alone (w = 0): python-control
    cl = g.uncertain_loop(proc).statespace(0.5)
    tau, T = proc.tau, proc.samples
    d = np.concatenate([np.zeros(tau), 10 * np.sin(np.arange(T))])
    y = ct.forced_response(cl, np.arange(T + tau), np.vstack([np.zeros(T + tau), d])).outputs
    np.testing.assert_allclose(fed.outputs[0], np.ravel(y)[tau:], atol=1e-9 * np.abs(y).max())
    # without uncertainty or disturbance the option changes nothing: u_0 = 0 either way
    nominal = ilc.DirectILCLoop(proc, g, feedback_trial0=True).run(trials=8)
    np.testing.assert_allclose(nominal.rms, ilc.DirectILCLoop(proc, g).run(trials=8).rms, rtol=1e-9)
    with pytest.raises(TypeError, match="feedback_trial0"):
        ilc.DirectILCLoop(proc, g, feedback_trial0="yes")


def test_a_loop_whose_law_or_process_is_replaced_runs_the_new_one():
    # the kernel form of a loop's law is made once and kept; replacing the law or the process
    # must not run the old one (against loops built with the new ones)
    proc4, proc2 = ilc.cases.injection_molding(tau=4), ilc.cases.injection_molding(tau=2)
    loop = ilc.ILCLoop(proc4, ilc.cases.paper_gains(1, "indirect"))
    first = loop.run(4, uncertainty="repeated", seed=2)
    loop.law = ilc.cases.paper_gains(2, "indirect")
    again = loop.run(4, uncertainty="repeated", seed=2)
    fresh = ilc.ILCLoop(proc4, ilc.cases.paper_gains(2, "indirect")).run(4, uncertainty="repeated", seed=2)
    np.testing.assert_array_equal(again.outputs, fresh.outputs)
    assert not np.array_equal(again.outputs, first.outputs)
    loop.process = proc2
    other = ilc.ILCLoop(proc2, ilc.cases.paper_gains(2, "indirect")).run(4, uncertainty="repeated", seed=2)
    np.testing.assert_array_equal(loop.run(4, uncertainty="repeated", seed=2).outputs, other.outputs)


def test_a_named_disturbance_is_the_processs_own_or_refused():
    base = ilc.cases.injection_molding(tau=4)
    g = ilc.cases.paper_gains(2, "indirect")
    # the case study declares the paper's level: the name means 10 sin(t) there, as an explicit signal does
    t = np.arange(base.samples)
    named = ilc.ILCLoop(base, g).run(4, disturbance="repetitive")
    explicit = ilc.ILCLoop(base, g).run(4, disturbance=10 * np.sin(t)[None])
    np.testing.assert_array_equal(named.rms, explicit.rms)
    # a process of another level gets its own sinusoid, not the paper's
    small = dataclasses.replace(base, disturbance_amplitude=1.0)
    np.testing.assert_allclose(ilc.ILCLoop(small, g).run(4, disturbance="repetitive").rms,
                               ilc.ILCLoop(base, g).run(4, disturbance=np.sin(t)[None]).rms, rtol=1e-12)
    # and one that declares none is refused, with what to do
    bare = ilc.BatchProcess(plant=base.plant, Bd=base.Bd, tau=4, alpha=200, reference=base.reference)
    with pytest.raises(ValueError, match="declares no disturbance level.*disturbance_amplitude"):
        ilc.ILCLoop(bare, g).run(3, disturbance="repetitive")
    with pytest.raises(ValueError, match="disturbance_bound"):
        ilc.ILCLoop(dataclasses.replace(base, disturbance_bound=None), g).run(3, disturbance="nonrepetitive")
    assert ilc.ILCLoop(bare, g).run(3, disturbance="none").rms.shape == (3,)
    with pytest.raises(ValueError, match="disturbance_bound: given without"):
        ilc.BatchProcess(plant=base.plant, Bd=base.Bd, tau=4, alpha=200, reference=base.reference,
                         disturbance_bound=5.0)
