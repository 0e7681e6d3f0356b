"""The certificate along the trial of the set-point learnt per delay (ilc.certify_per_delay): its bound
against the fit's gain on sampled uncertainties (computed from the loop's own lifted map at each
Delta, not from the certificate's channels), and its claim, a targets' distance from their fixed point
that never grows, checked on an experiment on an uncertain plant."""

import dataclasses
import itertools
import warnings

import control as ct
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.analysis.delay import setpoint_map

# one worker for the module: its certificate (a module fixture) would be computed by each
pytestmark = pytest.mark.xdist_group("per_delay_certificate")


@pytest.fixture(scope="module")
def cert(trial_wide, trial_law):
    return ilc.certify_per_delay(trial_wide, trial_law, radius=0.02)


def _deltas(radius, n, seed):
    """``n`` constant uncertainties of spectral norm ``radius``."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        D = rng.uniform(-1, 1, size=(2, 2))
        out.append(radius * D / np.linalg.norm(D, 2))
    return out


def test_the_bound_is_above_the_fit_gain_of_every_sampled_uncertainty(trial_wide, trial_law, cert):
    p = trial_wide.n_outputs
    # a delay changing between trials: every set of the range's delays the seen set can stop at
    subsets = {s for k in range(1, 5) for s in itertools.combinations(range(3, 7), k)}
    assert cert.certified and set(cert.bounds) == subsets
    G0 = {d: setpoint_map(trial_wide, trial_law, d)[p:] for d in trial_wide.delays}
    G = {(d, i): setpoint_map(trial_wide, trial_law, d, D)[p:]
         for d in trial_wide.delays for i, D in enumerate(_deltas(0.02, 6, 0))}
    for s in [(3, 4), (4, 6), (3, 4, 5, 6), (5,)]:
        P = np.linalg.pinv(np.vstack([G0[d] for d in s]))
        sampled = max(np.linalg.norm((G[d, i] - G0[d]) @ P, 2) for d in s for i in range(6))
        assert sampled > 0 and np.sqrt(len(s)) * sampled <= cert.bounds[s]
    # the worst seen set is two neighbouring delays: their maps nearly alike, the fit amplifies the error
    assert cert.worst == (3, 4) and cert.bound < 1
    # at radius 0 the model is the plant: the fit has no gain at all
    assert ilc.certify_per_delay(trial_wide, trial_law, radius=0.0).bound == 0.0
    # a constant delay: each delay alone, a smaller bound than any set of two
    const = ilc.certify_per_delay(dataclasses.replace(trial_wide, delay_varies="constant"), trial_law, radius=0.02)
    assert set(const.bounds) == {(d,) for d in range(3, 7)}
    assert const.bounds == {s: cert.bounds[s] for s in const.bounds} and const.bound < cert.bounds[(3, 4)]


def _fixed_point(process, law, Delta):
    """``(r, G0, Gd, star)``: the reference, the model's and the plant's maps at each delay, and the targets'
    fixed point (rows 1..alpha) with every delay seen, ``rho_d = r - dG_d P rho``."""
    p = process.n_outputs
    r = np.asarray(process.reference, dtype=float).reshape(-1)
    G0 = {d: setpoint_map(process, law, d) for d in process.delays}
    Gd = {d: setpoint_map(process, law, d, Delta) for d in process.delays}
    P = np.linalg.pinv(np.vstack([G0[d][p:] for d in process.delays]))
    K = np.vstack([(Gd[d] - G0[d])[p:] @ P for d in process.delays])
    star = np.linalg.solve(np.eye(K.shape[0]) + K, np.tile(r[p:], len(process.delays)))
    return r, G0, Gd, star.reshape(len(process.delays), -1)


def _rule(G_plant, G_model, r, seq, p):
    """The rule by its definition with each trial's delay named right, on a plant whose maps are
    ``G_plant`` (the model's ``G_model``): the targets (rows 1..alpha) after each trial."""
    v, targets, counts, out = np.zeros(G_model[seq[0]].shape[1]), {}, {}, []
    for k, d in enumerate(seq):
        e = r - G_plant[d] @ v
        if k > 0:
            n = counts.get(d, 0)
            t = e + G_model[d] @ v
            targets[d] = t if n == 0 else targets[d] + (t - targets[d]) / (n + 1)
            counts[d] = n + 1
            seen = sorted(targets)
            v = np.linalg.lstsq(np.vstack([G_model[x][p:] for x in seen]),
                                np.concatenate([targets[x][p:] for x in seen]), rcond=None)[0]
        else:
            v = r.copy()                    # any first set-point: the claim is about the targets after it
        out.append({x: t[p:].copy() for x, t in targets.items()})
    return out


@pytest.mark.parametrize("seed", [3, 8])
def test_on_an_uncertain_plant_the_targets_never_move_away_from_their_fixed_point(trial_wide, trial_law, cert, seed):
    # the module's claim: with every trial's delay named right, once no new delay comes the largest
    # distance of a delay's target from the fixed point never grows, and each visit shrinks it
    p = trial_wide.n_outputs
    Delta = _deltas(0.02, 1, seed)[0]
    r, G0, Gd, star = _fixed_point(trial_wide, trial_law, Delta)
    seq = [int(d) for d in np.random.default_rng(seed).integers(3, 7, size=41)]
    first = max(seq[1:].index(d) + 1 for d in trial_wide.delays)      # the trial the last new delay ran
    assert first < 20
    dist = np.array([max(np.linalg.norm(t[d] - star[i]) for i, d in enumerate(trial_wide.delays))
                     for t in _rule(Gd, G0, r, seq, p)[first:]])
    assert np.all(np.diff(dist) <= 1e-9 * dist[0]) and dist[-1] < dist[0]


def test_on_an_uncertain_plant_the_experiment_names_every_delay_and_its_targets_contract(trial_wide, trial_law, cert):
    # a plant 2 % off the model (a constant Delta of norm 0.02, the certificate's radius): every trial's delay
    # named right from its commands and outputs, the uncertainty itself found by the fit, and the targets'
    # distance from their fixed point (the rule's, on the plant's own maps) never growing once every delay ran
    p = trial_wide.n_outputs
    Delta = _deltas(0.02, 1, 3)[0]
    dA, dB = trial_wide.uncertainty.perturbation(Delta)
    plant = ct.ss(trial_wide.A + dA, trial_wide.B + dB, trial_wide.C, np.zeros((p, trial_wide.n_inputs)),
                  trial_wide.plant.dt)
    seq = [int(d) for d in np.random.default_rng(7).integers(3, 7, size=31)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.ModelWarning)
        ex = ilc.Experiment(trial_law, trial_wide, ilc.plant_with_trial_delays(plant, seq), contains_delay=True,
                            learn_per_delay=True)
        rms = ex.run(31).rms
    assert ex.per_delay.named == [None] + seq[1:]
    np.testing.assert_allclose(ex.per_delay.namer.fitted, Delta, rtol=0, atol=1e-6 * 0.02)
    star = _fixed_point(trial_wide, trial_law, Delta)[3]
    first = max(seq[1:].index(d) + 1 for d in trial_wide.delays)
    dist = np.array([max(np.linalg.norm(np.asarray(rec["per_delay"]["targets"][str(d)])[p:] - star[i])
                         for i, d in enumerate(trial_wide.delays)) for rec in ex._trials[first:]])
    assert first < 15 and np.all(np.diff(dist) <= 1e-9 * dist[0]) and dist[-1] < dist[0]
    assert rms[30] <= 0.05 * rms[0] and np.all(rms[1:] <= rms[0])


def test_a_trial_that_names_no_delay_keeps_the_fit(trial_wide, trial_law):
    # white noise of 20 % of the reference's peak: some trials after the first named one name none (and
    # those named are named right)
    seq = np.random.default_rng(0).integers(3, 7, size=16)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.ModelWarning)
        ex = ilc.Experiment(trial_law, trial_wide, ilc.plant_with_trial_delays(trial_wide.plant, [int(d) for d in seq]),
                            contains_delay=True, learn_per_delay=True,
                            noise=0.2 * float(np.max(np.abs(trial_wide.reference))), seed=1)
        sp = ex.run(16).setpoints
    assert all(n == d for n, d in zip(ex.per_delay.named[1:], seq[1:]) if n is not None)
    unnamed = [k for k, d in enumerate(ex.per_delay.named) if d is None and k > 1]
    assert unnamed
    # the experiment's certificate is this function's on its process and law
    at0 = ex.per_delay.certificate(0.0)
    assert at0.radius == 0.0 and at0.bound == 0.0 and set(at0.bounds) == {
        s for k in range(1, 5) for s in itertools.combinations(range(3, 7), k)}
    for k in unnamed:
        np.testing.assert_array_equal(sp[k + 1], sp[k])


def test_what_the_per_delay_certificate_refuses(trial_wide, trial_law):
    with pytest.raises(TypeError, match="expected an IndirectLaw .its set-point is what is learnt per delay., got"
                                        " DirectLaw"):
        ilc.certify_per_delay(trial_wide, ilc.cases.paper_gains(2, "direct").with_tau(4))
    with pytest.raises(ValueError, match="it states one delay .4.; learning per delay needs tau_range"):
        ilc.certify_per_delay(dataclasses.replace(trial_wide, tau_range=None), trial_law)
    with pytest.raises(ValueError, match="delay_varies='sample' changes the delay within a trial"):
        ilc.certify_per_delay(dataclasses.replace(trial_wide, delay_varies="sample"), trial_law)
    with pytest.raises(ValueError, match="the process states no uncertainty, so only radius 0 is defined; got 0.1"):
        ilc.certify_per_delay(dataclasses.replace(trial_wide, uncertainty=None), trial_law, radius=0.1)
    with pytest.raises(ValueError, match="radius"):
        ilc.certify_per_delay(trial_wide, trial_law, radius=-0.1)
