"""A delay that moves within the trial (``delay_varies="sample"``): the sector test along the trial, the
certificate that uses it and the range design that searches for it, judged by the maps of sequences
drawn (built sample by sample, not through the test's channel) and by the kernel."""

import dataclasses

import numpy as np
import pytest

import ilc_control as ilc
import ilc_control.analysis.certificates as certificates
import ilc_control.design.moving_range as moving_range
from ilc_control.analysis.delay import learning_map
from ilc_control.analysis.moving_delay import MovingDelayTest, moving_delay_channel, moving_delay_test
from ilc_control.laws.causal import natural_loop


@pytest.fixture(scope="module")
def moving():
    return dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6), delay_varies="sample")


@pytest.fixture(scope="module")
def slow():
    # the paper's Case 1 loop, feedback at a tenth and observer at half, built for delay 3; a tenth of the
    # inverse static gain learnt through a filter of pole 0.9
    return ilc.IndirectLaw(L=[[0.6881], [-0.45425]], K1=[[0.10637]], K2=[[-0.00048, -0.05203]], K3=[[0.0753]],
                           K4=[[0.0]], tau=3, filter_pole=0.9, error_lead=1)


def _sequences(proc, n, seed):
    return [np.random.default_rng(seed + i).integers(proc.delays[0], proc.delays[-1] + 1, size=proc.samples)
            for i in range(n)]


def _gains(proc, law, seq):
    """``s_i(t) = [d(t) > d_i]`` at the samples ``-tau_c .. T - 1`` (the commands issued before ``t = 0``
    meet the delay of ``t = 0``), sample-major, each difference ``m`` inputs wide."""
    m = proc.B.shape[1]
    s = [[1.0 if seq[max(t, 0)] > d else 0.0 for d in proc.delays[:-1] for _ in range(m)]
         for t in range(-law.tau, proc.samples)]
    return np.diag(np.ravel(s))


def test_the_channel_closed_through_a_sequence_is_that_sequences_map(moving, slow):
    direct = ilc.cases.paper_gains(2, "direct")
    filtered_direct = dataclasses.replace(direct, Ld=0.5 * direct.Ld, Kd1=0.1 * direct.Kd1, Kd2=[[0.05]],
                                          Kd3=[[0.0]], tau=5, filter_pole=0.7, error_lead=2)
    for law in (slow, filtered_direct):
        M0, U, V, H, nd, kq = moving_delay_channel(moving, law)
        assert nd == 3 and kq == 0 and M0.shape == (moving.samples,) * 2
        for seq in _sequences(moving, 3, 7):
            S = _gains(moving, law, seq)
            lft = M0 + U @ S @ np.linalg.solve(np.eye(S.shape[0]) - H @ S, V)
            np.testing.assert_allclose(lft, learning_map(moving, law, seq), rtol=0, atol=1e-12)


def test_a_slow_law_contracts_in_one_norm_for_every_sequence(moving, slow):
    test = moving_delay_test(moving, slow)
    assert test.certified and test.largest < 0 and test.bound < 1
    # the bound is for every sequence: the maps of sequences drawn, built sample by sample, are below it
    # (with the order's term the bound is within a few per mille of the largest norm found: square waves
    # between the range's ends and staircases come closest, so they are drawn too)
    t = np.arange(moving.samples)
    shaped = [np.where(t % p < h, 3, 6) for p, h in ((2, 1), (4, 2), (7, 3), (9, 4))] + \
             [3 + (t // w) % 4 for w in (1, 3)] + [6 - (t // w) % 4 for w in (2, 5)]
    norms = [np.linalg.norm(learning_map(moving, slow, seq), 2) for seq in _sequences(moving, 12, 100) + shaped]
    assert max(norms) <= test.bound
    # the kernel with a sequence of its own drawn for every trial: no trial above trial 0
    D = np.random.default_rng(3).integers(3, 7, size=(31, moving.samples))
    rms = ilc.ILCLoop(moving, slow).run(31, delay=D, keep="rms").rms
    assert np.max(rms[1:]) <= rms[0]


def test_a_fast_law_is_not_certified_by_the_sector_test(moving, slow):
    fast = dataclasses.replace(slow, K3=[[0.6]], filter_pole=0.5)
    test = moving_delay_test(moving, fast)
    assert not test.certified and test.largest > 0 and test.bound is None


def test_certify_covers_the_moving_delay_along_the_trial_and_says_where_a_radius_fails(moving, slow):
    cert = ilc.certify(moving, slow, radius=0.0)
    assert cert.certified and cert.inner and cert.trial
    assert all(v.certified and v.trial for v in cert.delays.values())
    assert "sector test" in cert.delays[4].how and "for every delay sequence" in cert.delays[4].how
    # at radius 0.1 the switched LMI holds within the trial, the test along it (with Delta's channel) not
    at = ilc.certify(moving, slow, radius=0.1)
    assert not at.certified and at.inner and at.trial is False and "does not hold" in at.delays[4].reason


def test_with_the_uncertainty_the_channel_is_every_sequence_and_deltas_map(moving, slow):
    M0, U, V, H, nd, kq = moving_delay_channel(moving, slow, uncertain=True)
    S = moving.samples + slow.tau
    nq = kq // S
    rng = np.random.default_rng(4)
    for seq in _sequences(moving, 2, 20):
        D = rng.uniform(-1, 1, size=(nq, nq))
        D = 0.2 * D / np.linalg.norm(D, 2)
        Sd = _gains(moving, slow, seq)
        Sf = np.block([[Sd, np.zeros((Sd.shape[0], kq))], [np.zeros((kq, Sd.shape[1])), np.kron(np.eye(S), D)]])
        lft = M0 + U @ Sf @ np.linalg.solve(np.eye(Sf.shape[0]) - H @ Sf, V)
        np.testing.assert_allclose(lft, learning_map(moving, slow, seq, D), rtol=0, atol=1e-12)


def test_at_a_radius_the_bound_covers_every_sequence_and_delta(moving, slow):
    test = moving_delay_test(moving, slow, radius=0.01)
    assert test.certified and test.bound < 1
    # the maps of sequences drawn at constant Delta of norm 0.01 (built sample by sample) are below it
    rng = np.random.default_rng(8)
    for seq in _sequences(moving, 4, 40):
        D = rng.uniform(-1, 1, size=(2, 2))
        D = 0.01 * D / np.linalg.norm(D, 2)
        assert np.linalg.norm(learning_map(moving, slow, seq, D), 2) <= test.bound
    with pytest.raises(ValueError, match="radius"):
        moving_delay_test(moving, slow, radius=-0.1)


def test_a_sequence_beyond_the_certified_bound_is_a_contradiction(moving, slow, monkeypatch):
    # the sequences drawn check the test: a bound of 0.3 that their maps (norms about 0.89) exceed
    monkeypatch.setattr(certificates, "moving_delay_test",
                        lambda proc, law, radius: MovingDelayTest(True, 0.09 - 1.0, np.ones(3)))
    with pytest.raises(ilc.CertificateError, match="the certificate is wrong") as info:
        ilc.certify(moving, slow, radius=0.0)
    assert info.value.status == ilc.Status.CONTRADICTION


def test_a_bound_by_a_hair_is_printed_below_one(moving, slow, monkeypatch):
    # a test value of -2e-5 bounds the maps by sqrt(1 - 2e-5) = 0.99999: four digits would print 1.0000, which
    # reads as no contraction; the certificate prints seven there, four otherwise
    for largest, printed in ((-2e-5, "0.9999900"), (-0.1, "0.9487")):
        monkeypatch.setattr(certificates, "moving_delay_test",
                            lambda proc, law, radius, v=largest: MovingDelayTest(True, v, np.ones(3)))
        assert f"||M||_2 <= {printed} for every delay sequence" in ilc.certify(moving, slow, radius=0.0).delays[4].how
        assert MovingDelayTest(True, largest, np.ones(3)).bound_text == printed
    assert MovingDelayTest(False, 0.3, np.ones(3)).bound_text == "none"


def test_the_test_refuses_what_it_cannot_judge(moving, slow):
    with pytest.raises(TypeError, match="law: expected an IndirectLaw or DirectLaw, got str"):
        moving_delay_test(moving, "Case 1")
    with pytest.raises(ValueError, match="one delay"):
        moving_delay_test(ilc.cases.injection_molding(tau=4), slow)


@pytest.fixture(scope="module")
def moving_design(moving):
    return ilc.design_over_delays(moving, ilc.cases.paper_gains(1, "indirect"))


def test_the_range_design_for_a_moving_delay_is_certified_and_learns(moving, moving_design):
    rd = moving_design
    assert rd.certificate.certified and all(v.trial for v in rd.certificate.delays.values())
    assert rd.law.filter_pole in moving_range.SAMPLE_POLES and rd.law.tau in moving.delays
    loop = ilc.ILCLoop(moving, rd)
    # a delay drawn anew at every sample of every trial: no trial above trial 0, and the error falls
    for seed in (0, 1):
        D = np.random.default_rng(seed).integers(3, 7, size=(31, moving.samples))
        rms = loop.run(31, delay=D, keep="rms").rms
        assert np.max(rms[1:]) <= rms[0] and rms[30] < rms[0]
    # at a constant delay the kernel reaches the converged error the lifted map gives
    rms = loop.run(400, delay=5, keep="rms").rms
    assert rms[-1] == pytest.approx(rd.delays[5]["converged_rms"], rel=1e-6)


def test_the_moving_design_takes_its_loop_built_for_a_longer_delay_where_the_test_holds(moving, moving_design):
    # the least sensitive loop of the grid is the one built for the range's shortest delay; the same loop
    # built for a longer delay tracks better, and the design takes the longest whose sector test holds at the
    # gain found: the same law built for 3 holds too but leaves more error at every constant delay (the
    # kernel after 400 trials, against the design's own converged error), and where one built a delay longer
    # is left, the search's test (stopped at the first multipliers that certify) does not hold for it
    from ilc_control.analysis.moving_delay import _holds

    law = moving_design.law
    assert law.tau > moving.delays[0]
    short = dataclasses.replace(law, tau=moving.delays[0])
    assert moving_delay_test(moving, short).certified
    loop = ilc.ILCLoop(moving, short)
    for d in moving.delays:
        assert loop.run(400, delay=d, keep="rms").rms[-1] > moving_design.delays[d]["converged_rms"] + 0.5
    if law.tau < moving.delays[-1]:
        assert not _holds(moving, dataclasses.replace(law, tau=law.tau + 1)).certified


def test_a_moving_delay_no_law_tried_covers_is_infeasible_with_the_tests_value(moving, monkeypatch):
    monkeypatch.setattr(moving_range, "SAMPLE_GAINS", (0.9,))
    monkeypatch.setattr(moving_range, "SAMPLE_POLES", (0.9,))
    with pytest.raises(ilc.InfeasibleDesignError, match=r"3\.\.6 \(1 sector tests\); the best test's"):
        ilc.design_over_delays(moving, ilc.cases.paper_gains(1, "indirect"))


def test_the_searchs_planes_are_its_slopes_and_lie_below_the_written_out_value(moving, slow, monkeypatch):
    # the search's subgradient (each multiplier's form at the maximiser): at a point off the optimum, where
    # the value is smooth, equal to the central differences of the test matrix written out whole; and the
    # plane it gives lies below that value at points drawn around (a supremum of forms affine in the
    # multipliers is convex), which is what lets every evaluation cut
    import ilc_control.analysis.moving_delay as md

    seen, real = {}, md._search

    def spy(largest, *args):
        seen["largest"] = largest
        return real(largest, *args)

    monkeypatch.setattr(md, "_search", spy)
    test = moving_delay_test(moving, slow)
    schur_top, nd = _written_out(moving, slow)

    def F(lam, mu):                                 # in the multipliers themselves, the differences' common
        return schur_top(np.full(nd, np.log(lam)), mu)

    lam, mu = 1.3 * test.multipliers[0], 0.5 * test.ordering
    f, ok, g = seen["largest"](np.r_[np.full(nd, np.log(lam)), mu / lam], slope=True)
    assert f == pytest.approx(F(lam, mu), rel=1e-8) and f > test.largest
    h = 1e-4 * lam
    np.testing.assert_allclose(g, [(F(lam + h, mu) - F(lam - h, mu)) / (2 * h),
                                   (F(lam, mu + h) - F(lam, mu - h)) / (2 * h)], rtol=1e-4)
    rng = np.random.default_rng(0)
    finite = 0
    for a, b in zip(lam * np.exp(rng.uniform(-0.7, 0.7, 12)), mu + lam * rng.uniform(-1.0, 1.0, 12)):
        value = F(a, b)
        if np.isfinite(value):
            finite += 1
            assert value >= f + g @ [a - lam, b - mu] - 1e-9 * (1 + abs(value))
    assert finite >= 6


@pytest.mark.parametrize("wall, least, at", [(None, 0.0, (2.0, 1.0)), (2.5, 0.5, (2.5, 1.25))])
def test_the_cutting_planes_find_the_least_of_a_convex_function_with_kinks(wall, least, at):
    # f(x) = |x0 - 2| + 2 |x1 - x0 / 2|: least 0 at (2, 1), two kinks through it; with a wall (f infinite
    # for x0 <= 2.5, as the test's value where -X on p is not definite, the form x0 - 2.5 given there) the
    # infimum 0.5 at the wall
    from ilc_control.analysis.cutting_planes import cutting_planes

    def value(x):
        if wall is not None and x[0] <= wall:
            return np.inf, (x[0] - wall, np.array([1.0, 0.0]))      # the domain's form x0 - wall > 0
        return abs(x[0] - 2) + 2 * abs(x[1] - x[0] / 2), np.array([np.sign(x[0] - 2) - np.sign(x[1] - x[0] / 2),
                                                                    2 * np.sign(x[1] - x[0] / 2)])

    x = cutting_planes(value, np.array([6.0, 0.5]), lambda x: np.r_[x[0], x[0]], 60)
    assert value(x)[0] == pytest.approx(least, abs=1e-3)
    np.testing.assert_allclose(x, at, atol=1e-2)


def test_the_least_sensitive_loops_are_those_of_the_full_ranking(moving):
    # the pruned ranking against every loop's norm computed by numpy's SVD and sorted (ties by order); the
    # window's bound against the block of the whole channel it claims to be, and below its norm
    from ilc_control.design.moving_range import SAMPLE_WINDOW, _window_bound, least_sensitive

    base = ilc.cases.paper_gains(1, "indirect")
    laws = [dataclasses.replace(base, K1=a * base.K1, K2=a * base.K2, L=b * base.L, tau=t)
            for a in (1.0, 0.3, 0.1) for b in (1.0, 0.5) for t in (3, 4)]
    laws = [law for law in laws if all(np.max(np.abs(np.linalg.eigvals(
        natural_loop(moving, law.controller(moving), delay=d).A))) < 1 for d in moving.delays)]
    Hs = [moving_delay_channel(moving, law)[3] for law in laws]
    norms = [np.linalg.norm(H, 2) for H in Hs]
    full = [laws[i] for i in sorted(range(len(laws)), key=lambda i: (norms[i], i))]
    assert len(laws) >= 4
    for count in (1, 3, len(laws)):
        assert [id(x) for x in least_sensitive(moving, laws, count)] == [id(x) for x in full[:count]]
    b = 3 * moving.B.shape[1]                                 # three differences over 3..6
    for law, H, n in zip(laws, Hs, norms):
        # a window of samples inside the trial (the first of them after the controller's blind samples)
        first = law.tau + 20
        block = H[first * b:(first + SAMPLE_WINDOW) * b, first * b:(first + SAMPLE_WINDOW) * b]
        assert _window_bound(moving, law) == pytest.approx(np.linalg.norm(block, 2), rel=1e-12)
        assert 0.5 * n < _window_bound(moving, law) <= n * (1 + 1e-12)


def test_the_window_bound_is_a_block_of_the_channel_on_a_two_input_plant():
    # two inputs and two differences (delays 1..3): the blocks are 4 x 4, each difference its own columns
    import control as ct
    from ilc_control.design.moving_range import SAMPLE_WINDOW, _window_bound

    rng = np.random.default_rng(3)
    A, B, C = np.diag([0.5, -0.3, 0.2]), rng.normal(size=(3, 2)), rng.normal(size=(2, 3))
    proc = ilc.BatchProcess(plant=ct.ss(A, B, C, np.zeros((2, 2)), 1), Bd=rng.normal(size=(3, 1)), tau=2, alpha=60,
                            reference=np.ones((2, 61)), tau_range=(1, 3), delay_varies="sample")
    law = ilc.IndirectLaw(L=0.05 * rng.normal(size=(3, 2)), K1=0.05 * rng.normal(size=(2, 2)),
                          K2=0.05 * rng.normal(size=(2, 3)), K3=0.1 * np.eye(2), K4=np.zeros((2, 2)), tau=2,
                          filter_pole=0.5)
    H = moving_delay_channel(proc, law)[3]
    b, first = 4, law.tau + 5
    assert H.shape == (63 * b, 63 * b)                        # samples -2 .. 60, as the channel lifts them
    block = H[first * b:(first + SAMPLE_WINDOW) * b, first * b:(first + SAMPLE_WINDOW) * b]
    assert _window_bound(proc, law) == pytest.approx(np.linalg.norm(block, 2), rel=1e-12)
    assert _window_bound(proc, law) <= np.linalg.norm(H, 2)


def _written_out(moving, law):
    """The test matrix written out whole (not the test's Schur parts): X = [M0 U]'[M0 U] - diag(I, 0) plus the
    sector form sum_i lambda_i <p_i, V v + H p - p> and the order's; the largest eigenvalue of its Schur
    complement on v at log-multipliers ``loglam`` and the order's ``mu`` (infinite where X on p is not
    negative definite)."""
    from ilc_control.analysis.delay import CONTRACTION_TOL

    M0, U, V, H, nd, kq = moving_delay_channel(moving, law)
    n, k = M0.shape[0], V.shape[0]
    group = np.tile(np.arange(nd), k // nd)          # one input: the differences interleave sample by sample
    # the delays' order: p_j(t) = s_j(t) w_j(t) is 0 where s_i(t) = 0 for i < j, so sum_t <p_j(t), w_i(t) -
    # p_i(t)> = p' D (V v + H p - p) = 0 with D taking w_i(t) to p_j(t)'s place
    D = np.zeros((k, k))
    for t in range(k // nd):
        for i in range(nd):
            for j in range(i + 1, nd):
                D[t * nd + j, t * nd + i] = 1.0

    def schur_top(loglam, mu):
        lam = np.exp(loglam)[group]
        Xvv = M0.T @ M0 - np.eye(n)
        Xpv = U.T @ M0 + 0.5 * lam[:, None] * V + 0.5 * mu * D @ V
        Xpp = U.T @ U + 0.5 * (lam[:, None] * H + (lam[:, None] * H).T) - np.diag(lam)
        DH = D @ (H - np.eye(k))
        Xpp = Xpp + 0.5 * mu * (DH + DH.T) + CONTRACTION_TOL * np.eye(k)
        try:
            np.linalg.cholesky(-Xpp)                 # the part on the differences negative definite
        except np.linalg.LinAlgError:
            return np.inf
        return float(np.linalg.eigvalsh(Xvv - Xpv.T @ np.linalg.solve(Xpp, Xpv))[-1])

    return schur_top, nd


def test_the_verdict_is_the_test_matrix_at_its_multipliers_and_a_longer_search_gains_little(moving, slow):
    from scipy.optimize import minimize

    schur_top, nd = _written_out(moving, slow)
    test = moving_delay_test(moving, slow)
    x, mu = np.log(test.multipliers), test.ordering
    assert schur_top(x, mu) == pytest.approx(test.largest, rel=1e-8)
    # the order's term is what certifies this far: without it, at the same multipliers, the value is higher
    assert schur_top(x, 0.0) > test.largest + 0.05
    # each difference its own multiplier, searched longer from there: the bound hardly moves (on the case
    # study the common value the test stops at is within 1e-5 of it)
    y0 = np.r_[x, mu]
    longer = minimize(lambda y: min(schur_top(y[:nd], y[nd]), 1e300), y0, method="Nelder-Mead",
                      options={"maxiter": 40, "initial_simplex": np.vstack([y0, y0 + 0.5 * np.eye(nd + 1)])})
    assert test.largest - longer.fun < 1e-3
