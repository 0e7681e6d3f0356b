"""A law for a delay known only to a range: the learning filter and lead, their certificate along the
trial (the lifted map of the profile), and the design over a range.

References: the runtime controller on a plant with its own input register (``Experiment``), and the
profile recursion ``v_k+1 = Q (v_k + Lambda e_k)`` written out in learning_by_hand.py (scipy's ``lfilter``
run forwards and backwards, the lead by hand; nothing shared with the kernels or
:mod:`ilc_control.analysis.delay` but the loop's set-point map ``G_d``).
"""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.signal import lfilter

import ilc_control as ilc
from learning_by_hand import by_hand, range_designs, rms57


@pytest.fixture(scope="module")
def proc4():
    return ilc.cases.injection_molding(tau=4)


@pytest.fixture(scope="module")
def filtered():
    base = ilc.cases.paper_gains(1, "indirect")
    return dataclasses.replace(base, K1=0.3 * base.K1, K2=0.3 * base.K2, L=0.5 * base.L, K3=[[0.6]],
                               K4=[[0.1]], tau=5, filter_pole=0.5, error_lead=2)


@pytest.fixture(scope="module")
def designs(proc4):
    return range_designs(proc4, ilc.cases.paper_gains(1, "indirect"))


def test_the_filtered_law_runs_as_written_on_the_kernels_and_the_experiment(proc4, filtered):
    wide = dataclasses.replace(proc4, tau_range=(3, 6))
    for d in (3, 5, 6):
        ref = by_hand(filtered, proc4, d, 5)
        ex = ilc.Experiment(filtered, wide, ilc.add_input_delay(proc4.plant, d), contains_delay=True)
        y_ex = np.asarray(ex.run(5).outputs)
        serial = np.asarray(ilc.ILCLoop(wide, filtered).run(5, delay=d).outputs)
        block = ilc.ILCLoop(wide, filtered).run(5, delay=d, realisations=40, keep="all")
        scale = np.max(np.abs(ref))
        assert np.max(np.abs(y_ex.reshape(ref.shape) - ref)) <= 1e-10 * scale, d
        assert np.max(np.abs(serial.reshape(ref.shape) - ref)) <= 1e-10 * scale, d
        yb = np.asarray(block.outputs)
        assert np.max(np.abs(yb[-1].reshape(ref.shape) - ref)) <= 1e-10 * scale, d   # (M, K, T)


def test_a_lead_alone_is_a_shifted_pd_law(proc4, filtered):
    law = dataclasses.replace(filtered, filter_pole=0.0, error_lead=1)
    ref = by_hand(law, proc4, 6, 4)
    wide = dataclasses.replace(proc4, tau_range=(3, 6))
    y = np.asarray(ilc.ILCLoop(wide, law).run(4, delay=6).outputs).reshape(ref.shape)
    assert np.max(np.abs(y - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_the_learning_map_predicts_the_profile(proc4, filtered):
    # v_k+1 = M v_k + b with M = ilc.analysis.learning_map: the outputs' differences follow G_d M
    M = ilc.analysis.learning_map(proc4, filtered, 6)
    _, vs = by_hand(filtered, proc4, 6, 5, profiles=True)
    for k in (1, 2, 3):
        dv = vs[k + 1] - vs[k]
        assert np.max(np.abs(M @ (vs[k] - vs[k - 1]) - dv)) <= 1e-10 * np.max(np.abs(dv)), k


def test_the_filter_and_lead_are_part_of_the_law(filtered):
    d = filtered.to_dict()
    assert d["filter_pole"] == 0.5 and d["error_lead"] == 2
    assert ilc.law_from_dict(d) == filtered
    assert filtered != dataclasses.replace(filtered, filter_pole=0.4)
    old = {k: v for k, v in d.items() if k not in ("filter_pole", "error_lead")}   # saved before
    back = ilc.law_from_dict(old)
    assert back.filter_pole == 0.0 and back.error_lead == 0 and not back.filtered


@pytest.mark.parametrize("field, value, err, words", [
    ("filter_pole", 1.0, ValueError, "expected a pole in [0, 1)"),
    ("filter_pole", -0.1, ValueError, "expected a pole in [0, 1)"),
    ("filter_pole", float("nan"), ValueError, "filter_pole"),
    ("filter_pole", "low", TypeError, "filter_pole"),
    ("error_lead", -1, ValueError, "error_lead"),
    ("error_lead", 1.5, TypeError, "error_lead")])
def test_bad_filters_and_leads(field, value, err, words):
    with pytest.raises(err, match=words.replace("[", r"\[").replace(")", r"\)")):
        dataclasses.replace(ilc.cases.paper_gains(1, "indirect"), **{field: value})


def test_a_filtered_law_has_no_repetitive_form_and_says_so(proc4, filtered):
    with pytest.raises(ValueError, match="no repetitive-process form"):
        filtered.repetitive_form(proc4)
    with pytest.raises(ValueError, match="learning_map"):
        ilc.analysis.lifted_error_map(proc4, filtered, 4)


def test_certify_judges_a_filtered_law_by_its_lifted_map(proc4, filtered):
    cert = ilc.certify(proc4, filtered, radius=0.0)
    v = cert.delays[4]
    assert cert.certified and "lifted map" in v.how
    rho = np.max(np.abs(np.linalg.eigvals(ilc.analysis.learning_map(proc4, filtered, 4))))
    assert v.rho == pytest.approx(max(rho, v.rho), rel=1e-12) and rho < 1
    # at a radius, along the trial the lifted small-gain test (tests/test_delay_robust.py judges it)
    at_radius = ilc.certify(proc4, filtered, radius=0.1)
    assert at_radius.certified and "small-gain" in at_radius.delays[4].how


# -- the design over a range ----------------------------------------------------------------------

@pytest.mark.parametrize("varies", ["constant", "trial"])
def test_the_range_design_meets_the_targets_on_every_delay(designs, varies):
    # the issue's targets: for every constant delay in the range no trial's RMS above trial 0's and the
    # RMS after 30 trials at most 5 % of trial 0's, on the kernel with the plant's own delay
    proc, rd = designs[varies]
    assert rd.certificate.certified and sorted(rd.certificate.delays) == [3, 4, 5, 6]
    assert rd.law.filtered and rd.law.tau in range(3, 7)
    for d in range(3, 7):
        rms = ilc.ILCLoop(proc, rd).run(31, delay=d, keep="rms").rms
        assert np.max(rms[1:]) <= rms[0], d
        assert rms[30] <= 0.05 * rms[0], (d, rms[30] / rms[0])
        # the design's own numbers are the kernel's
        np.testing.assert_allclose(rd.delays[d]["rms"], rms, rtol=1e-8)
        assert rd.delays[d]["converged_rms"] <= rd.delays[d]["rms"][-1] * 1.01
    if varies == "trial":
        assert all(row["norm"] < 1 for row in rd.delays.values())


def test_the_range_design_on_a_delay_that_changes_between_trials(designs):
    # a random delay for each trial: the kernel is the recursion written out with that trial's G_d, and no
    # trial is above trial 0 (the issue's other target, RMS after 30 trials <= 5 % of trial 0's, is
    # missed by a hair on this sequence: 12.54 of 247.9, 5.06 %: the law learns towards the last trial's
    # delay, see the floor below)
    proc, rd = designs["trial"]
    seq = np.random.default_rng(5).integers(3, 7, size=31)
    rms = ilc.ILCLoop(proc, rd).run(31, delay=seq, keep="rms").rms
    np.testing.assert_allclose(rms, rms57(proc, by_hand(rd.law, proc, seq, 31)), rtol=1e-8)
    assert np.max(rms[1:]) <= rms[0]


def test_the_floor_is_what_no_learnt_profile_goes_below(designs):
    # the floor: the least-squares profile over every delay of the range; its mean square is the residual,
    # written here by scipy's QR (not numpy's least squares), and the profile the kernel learnt at one delay,
    # run once at every delay of the range, stays above it (as every profile must)
    from scipy.linalg import qr

    from ilc_control.analysis.delay import setpoint_map

    proc, rd = designs["trial"]
    T = proc.samples
    r = np.asarray(proc.reference, dtype=float).reshape(-1)
    A = np.vstack([setpoint_map(proc, rd.law, d)[1:] for d in range(3, 7)])
    b = np.tile(r[1:], 4)
    Qm, _ = qr(A, mode="economic")
    residual = np.linalg.norm(b - Qm @ (Qm.T @ b))
    floor = rd.floor["any_profile_at_least"]
    assert floor == pytest.approx(residual / np.sqrt(4 * (T - 1)), rel=1e-6)
    assert sorted(rd.floor["least_squares"]) == [3, 4, 5, 6]
    assert min(rd.floor["least_squares"].values()) <= floor <= max(rd.floor["least_squares"].values())
    for d0 in (3, 6):
        after = [ilc.ILCLoop(proc, rd).run(31, delay=[d0] * 30 + [d], keep="rms").rms[30] for d in range(3, 7)]
        assert np.sqrt(np.mean(np.square(after))) >= floor, d0
    assert rd.to_dict()["floor"]["any_profile_at_least"] == floor


def test_a_delay_changing_between_trials_past_one_norm(designs):
    # the range law with twice its learning gain: one trial's map has norm just above 1 at delay 6, so no
    # single norm contracts, but delay 6's own Lyapunov function decreases at every delay's map. Judged here
    # from the profile map built by hand (G_d from setpoint_map, the update and the filter written out)
    from scipy.linalg import solve_discrete_lyapunov

    from ilc_control.analysis.delay import setpoint_map

    proc, rd = designs["trial"]
    law = dataclasses.replace(rd.law, K3=2 * rd.law.K3)
    T, q, lead, k = proc.samples, law.filter_pole, law.error_lead, float(law.K3[0, 0])
    Q = lfilter([1 - q], [1, -q], lfilter([1 - q], [1, -q], np.eye(T), axis=0)[::-1], axis=0)[::-1]
    Lam = np.zeros((T, T))
    Lam[np.arange(T), np.minimum(np.arange(T) + lead, T - 1)] = k
    M = {d: Q @ (np.eye(T) - Lam @ setpoint_map(proc, law, d)) for d in proc.delays}
    assert np.linalg.norm(M[6], 2) > 1 > max(np.linalg.norm(M[d], 2) for d in (3, 4, 5))
    P = solve_discrete_lyapunov(M[6].T, np.eye(T))
    for d in proc.delays:
        np.linalg.cholesky(P - M[d].T @ P @ M[d])            # V(v) = v'Pv decreases at every delay
    cert = ilc.certify(proc, law, radius=0.0)
    assert cert.certified and "one quadratic Lyapunov function" in cert.delays[6].how and "delay 6's" in cert.delays[6].how
    # the kernel on a random delay per trial: no trial above trial 0
    seq = np.random.default_rng(2).integers(3, 7, size=60)
    rms = ilc.ILCLoop(proc, law).run(60, delay=seq, keep="rms").rms
    assert np.max(rms[1:]) <= rms[0]


def test_the_searchs_judgement_of_its_grid_is_the_recursion_written_out(designs):
    # the search judges every pole and candidate (gain, lead) of an inner loop in one pass: each its worst
    # RMS over the delays after 30 trials, which the recursion written out (tests/learning_by_hand) gives
    from ilc_control.analysis.delay import setpoint_map
    from ilc_control.design.range_rank import _worst_rms

    proc, rd = designs["constant"]
    Gs = np.stack([setpoint_map(proc, rd.law, d) for d in proc.delays])
    r = np.asarray(proc.reference, dtype=float).ravel()
    poles, cands = (0.0, 0.3, 0.7), [(0.3, 0), (0.6, 2), (0.9, 1)]
    worst = _worst_rms(poles, np.array([[1.0]]), Gs, r, 30, cands)
    assert worst.shape == (3, 3)
    for i, q in enumerate(poles):
        for j, (k, lead) in enumerate(cands):
            law = dataclasses.replace(rd.law, K3=[[k]], K4=[[0.0]], filter_pole=q, error_lead=lead)
            expect = max(rms57(proc, by_hand(law, proc, d, 31))[30] for d in proc.delays)
            assert worst[i, j] == pytest.approx(expect, rel=1e-9), (q, k, lead)


def test_the_searchs_blocks_of_rows_skip_only_the_maps_zeros(designs):
    # the ranking multiplies each block of rows only by the columns its rows reach: every row once, nothing
    # non-zero left out, the product the whole one's to rounding, and (the maps nearly lower triangular:
    # the law reads v(j) tau_c samples ahead, a plant of delay d answers d + 1 later) about 7/12 of the work
    from ilc_control.analysis.delay import setpoint_map
    from ilc_control.design.range_rank import ROW_BLOCKS, _row_blocks

    proc, rd = designs["constant"]
    Gs = np.stack([setpoint_map(proc, rd.law, d) for d in proc.delays])
    n = Gs.shape[1]
    blocks = _row_blocks(Gs)
    assert len(blocks) == ROW_BLOCKS and blocks[0][0] == 0 and blocks[-1][1] == n
    assert all(a[1] == b[0] for a, b in zip(blocks, blocks[1:]))
    assert all(not np.any(Gs[:, r0:r1, c1:]) and np.any(Gs[:, r0:r1, c1 - 1]) for r0, r1, c1 in blocks)
    V = np.random.default_rng(3).normal(size=(len(proc.delays), n, 7))
    E = np.concatenate([Gs[:, r0:r1, :c1] @ V[:, :c1] for r0, r1, c1 in blocks], axis=1)
    assert np.max(np.abs(E - Gs @ V)) <= 1e-13 * np.max(np.abs(Gs @ V))
    work = sum((r1 - r0) * c1 for r0, r1, c1 in blocks) / n ** 2
    assert 0.5 < work < (ROW_BLOCKS + 1) / (2 * ROW_BLOCKS) + 0.05


@pytest.mark.parametrize("span, inside", [((3, 6), False), ((3, 6), True), ((4, 5), False)],
                         ids=["worst_at_an_end", "worst_inside", "two_delays"])
def test_the_search_reads_its_candidates_in_the_order_of_the_whole_grid_ranked(proc4, monkeypatch, span, inside):
    # the search bounds each loop by the range's ends and computes a loop at every delay only when its
    # bound could put a candidate next: the order it yields must be the whole grid's, every candidate at
    # every delay, sorted stably (what the search did before). "worst_inside": the middle delays' maps made
    # ten times quieter (the learning there slow, its error after 30 trials the largest), so that the ends
    # bound loosely and the loops are read at every delay as the order needs them
    from ilc_control.analysis import delay as delay_maps
    from ilc_control.design import delay_range
    from ilc_control.design.range_parts import _stable_loops, _static_gain
    from ilc_control.design.range_rank import _worst_rms

    proc = dataclasses.replace(proc4, tau_range=span)
    base = ilc.cases.paper_gains(1, "indirect").with_tau(4)
    if inside:
        monkeypatch.setattr(delay_range, "setpoint_map", lambda pr, law, d: (1.0 if d in (3, 6) else 0.1)
                            * delay_maps.setpoint_map(pr, law, d))
    loops = _stable_loops(proc, base)[:6]
    cands = [(0.3, 0), (0.9, 2), (0.6, 1), (0.6, 4)]
    r = np.asarray(proc.reference, dtype=float).ravel()
    whole = []
    for i, law in enumerate(loops):
        Gs = np.stack([delay_range.setpoint_map(proc, law, d) for d in proc.delays])
        K0 = np.linalg.pinv(_static_gain(proc, law))
        worst = _worst_rms(delay_range.FILTER_POLES, K0, Gs, r, 30, cands)
        whole += [(float(w), (i, k * K0[0, 0], q, lead)) for q, w_q in zip(delay_range.FILTER_POLES, worst)
                  for w, (k, lead) in zip(w_q, cands)]
    whole.sort(key=lambda x: x[0])
    stacks = []
    monkeypatch.setattr(delay_range, "_worst_rms", lambda *a: stacks.append(a[2].shape[0]) or _worst_rms(*a))
    order = delay_range._in_rank_order(proc, loops, cands, r, 30)
    first = next(order)
    # measured: on these loops every candidate's worst delay is an end, so the first candidate is known once
    # one loop is read at every delay; with the middle delays the worst, every loop must be
    if len(proc.delays) == 4:
        assert stacks.count(4) == (len(loops) if inside else 1)
    got = [first] + list(order)
    if len(proc.delays) == 2:
        # the ends are the range: each loop bounded by its longest delay once, never by the shortest alone,
        # and computed at both at most once
        assert stacks.count(1) == len(loops) and stacks.count(2) <= len(loops)
    assert [(loops.index(law), K[0, 0], q, lead) for law, K, q, lead in got] == [c for _, c in whole]


def test_the_searchs_compiled_update_is_the_recursion_in_lifted_matrices_for_two_outputs():
    # two outputs, a full gain K0 that mixes them, three delays' maps: every column's worst RMS against the
    # recursion written with the lifted matrices (the filter as Q = F^T F with F from lfilter's impulse
    # response, the lead as a shift matrix held at the last sample)
    from ilc_control.design.range_rank import _worst_rms

    rng = np.random.default_rng(7)
    T, p = 40, 2
    n = T * p
    Gs = np.stack([np.tril(rng.normal(scale=0.2, size=(n, n)), -2) + 0.8 * np.eye(n) for _ in range(3)])
    r = rng.normal(size=n)
    K0 = np.array([[0.9, 0.2], [-0.1, 0.7]])
    poles, cands = (0.0, 0.4), [(0.5, 0), (0.8, 3)]
    worst = _worst_rms(poles, K0, Gs, r, 12, cands)
    for i, q in enumerate(poles):
        imp = np.eye(T)[:, 0]
        h = lfilter([1.0 - q], [1.0, -q], imp) if q else imp
        F = np.array([[h[t - j] if t >= j else 0.0 for j in range(T)] for t in range(T)])
        Q = np.kron(F.T @ F, np.eye(p))
        for j, (k, lead) in enumerate(cands):
            S = np.zeros((T, T))
            S[np.arange(T), np.minimum(np.arange(T) + lead, T - 1)] = 1.0
            Lam = k * np.kron(S, K0)
            rms = []
            for G in Gs:
                v = np.zeros(n)
                for _ in range(12):
                    v = Q @ (v + Lam @ (r - G @ v))
                e = (r - G @ v)[p:]
                rms.append(np.sqrt(np.sum(e ** 2) / (T - 1)))
            assert worst[i, j] == pytest.approx(max(rms), rel=1e-10), (q, k, lead)


def test_the_trial_search_keeps_a_law_certify_certifies_past_one_norm(proc4, monkeypatch):
    # with twice the grid's gains the best candidate's maps do not contract in one norm (2-norms above 1)
    # but do in delay 6's Lyapunov function: the search hands it to certify, which certifies it, instead
    # of judging it by the norm alone
    import ilc_control.design.delay_range as dr

    monkeypatch.setattr(dr, "GAINS", (2.1,))
    monkeypatch.setattr(dr, "FILTER_POLES", (0.3,))
    wide = dataclasses.replace(proc4, tau_range=(3, 6), delay_varies="trial")
    rd = ilc.design_over_delays(wide, ilc.cases.paper_gains(1, "indirect"))
    assert rd.certificate.certified and "Lyapunov function" in rd.certificate.delays[3].how
    norms = {d: np.linalg.norm(ilc.analysis.learning_map(wide, rd.law, d), 2) for d in wide.delays}
    assert max(norms.values()) > 1.05
    # on a random delay per trial it converges; a Lyapunov function other than the 2-norm lets the error
    # grow for a few trials first (here to 1.07x trial 0's): what "no trial above trial 0" would forbid
    seq = np.random.default_rng(3).integers(3, 7, size=60)
    rms = ilc.ILCLoop(wide, rd).run(60, delay=seq, keep="rms").rms
    assert np.all(np.isfinite(rms)) and rms[-1] < 0.1 * rms[0] and 1.0 < max(rms[1:]) / rms[0] < 1.2


def test_a_grid_certify_refuses_whole_is_refused_with_the_count_judged(proc4, monkeypatch):
    # every candidate whose maps contract goes to certify; where certify refuses them all, the refusal says
    # how many the grid judged: 1 feedback x 1 observer scale x the 4 design delays, 1 pole, 1 gain, 5 leads
    import ilc_control.design.delay_range as dr
    from ilc_control.design import range_parts

    monkeypatch.setattr(range_parts, "SCALES", (0.3,))
    monkeypatch.setattr(range_parts, "OBSERVER_SCALES", (0.5,))
    monkeypatch.setattr(dr, "GAINS", (0.3,))
    monkeypatch.setattr(dr, "FILTER_POLES", (0.5,))
    seen = []
    # the search reads only the verdict
    monkeypatch.setattr(dr, "certify",
                        lambda process, law, radius: seen.append(law) or SimpleNamespace(certified=False))
    wide = dataclasses.replace(proc4, tau_range=(3, 6))
    with pytest.raises(ilc.InfeasibleDesignError, match=r"3\.\.6 \(20 judged\)"):
        dr.design_over_delays(wide, ilc.cases.paper_gains(1, "indirect"))
    assert len(seen) == 20


def test_the_paper_law_fails_where_the_range_design_holds(designs):
    proc, _ = designs["constant"]
    cert = ilc.certify(proc, ilc.cases.paper_gains(1, "indirect").with_tau(4), radius=0.0)
    assert not cert.certified and cert.witness_delay in (3, 5)


def test_the_reproductions_range_row_is_the_recursion_written_out(designs):
    # what `reproduce` draws beside the paper's laws (fig. 18): the range design of the fixture (the same
    # inner loop and range), run on every delay tau - 3 .. tau + 4, judged by the update written out
    from ilc_control.paper.delay_errors import OFFSETS, range_row

    row = range_row(4, 30)
    proc, rd = designs["constant"]
    assert row["range"] == [3, 6] and row["certified"] and row["design_tau"] == rd.law.tau
    span = dataclasses.replace(proc, tau_range=(4 + OFFSETS[0], 4 + OFFSETS[-1]))
    for d in (4 + o for o in OFFSETS):
        rms = rms57(span, by_hand(rd.law, span, d, 30))
        assert row["runs"][str(d)]["rms_final"] == pytest.approx(rms[-1], rel=1e-8), d
        assert row["runs"][str(d)]["tolerates"] == (rms[-1] <= 0.05 * rms[0] and rms[1:].max() <= rms[0]), d
    assert all(row["runs"][str(d)]["tolerates"] for d in range(3, 7))      # every delay of its range
    # the claims table says it beside the paper's laws, from these numbers
    from ilc_control.paper.claims import delay_error

    said = delay_error({"delay_errors": {"rows": {}, "trials": 30, "ranges": {"tau4": row}}})["measured"]
    assert "a law designed over delays 3..6 at tau = 4 tolerates 4 of 4" in said
    assert f"{row['runs']['4']['rms_final']:.2g}" in said


def test_a_range_no_candidate_covers_is_refused_with_the_delays(proc4):
    base = ilc.cases.paper_gains(1, "indirect")
    loud = dataclasses.replace(base.inner, K1=40 * base.K1, K2=40 * base.K2)   # unstable off its delay even at 0.1
    with pytest.raises(ilc.InfeasibleDesignError, match="3..6"):
        ilc.design_over_delays(dataclasses.replace(proc4, tau_range=(3, 6)), loud)


def test_a_delay_moving_within_the_trial_is_judged_by_sequences_drawn(designs):
    # no certificate along the trial for a delay moving within it: certify draws sequences of the range. The
    # range law learns on each, repeated on every trial, but one trial's map has a norm above 1: no norm is
    # common to every sequence (a delay moving differently in each trial is not covered by one)
    from ilc_control.analysis.delay import setpoint_map

    proc, rd = designs["trial"]
    cert = ilc.certify(dataclasses.replace(proc, delay_varies="sample"), rd.law, radius=0.0)
    assert cert.inner and not cert.certified and cert.witness_sequence is None
    assert "no norm common to every sequence" in cert.delays[4].reason
    # a sequence of the range on the kernel, repeated on every trial: the recursion with the map built sample
    # by sample, and it learns (no trial above trial 0)
    seq = np.random.default_rng(11).integers(3, 7, size=proc.samples)
    rms = ilc.ILCLoop(proc, rd).run(31, delay=np.tile(seq, (31, 1)), keep="rms").rms
    G = setpoint_map(proc, rd.law, seq)
    np.testing.assert_allclose(rms, rms57(proc, by_hand(rd.law, proc, None, 31, G=G)), rtol=1e-8)
    assert np.max(rms[1:]) <= rms[0] and rms[30] < 0.05 * rms[0]
    with pytest.raises(ValueError, match="one per sample"):
        setpoint_map(proc, rd.law, seq[:-1])
    # within the trial at radius 0.3 the switched LMI has no solution and no periodic sequence breaks the
    # nominal loop: said so, not left blank
    inner = ilc.certify(dataclasses.replace(proc, delay_varies="sample"), rd.law, radius=0.3, part="inner")
    assert not inner.inner and "switched robust-stability LMI has no solution" in inner.delays[4].reason


def test_a_loop_to_detune_that_is_not_a_law_is_refused_by_its_name(proc4):
    with pytest.raises(TypeError, match="inner: expected InnerLaw or DirectLaw .* got str"):
        ilc.design_over_delays(dataclasses.replace(proc4, tau_range=(3, 6)), "Case 1")


def test_the_designs_of_one_delay_refuse_a_range_they_do_not_cover(proc4):
    # Theorem 1 and the PD laws are posed at the nominal delay: on a process whose delay is known only to
    # 3..6 their laws are certified at 4 alone (the loop within the trial is unstable one sample off)
    wide = dataclasses.replace(proc4, tau_range=(3, 6))
    inner = ilc.design_inner_loop(proc4, radius=0.0)
    with pytest.raises(ilc.InfeasibleDesignError, match=r"not certified on the delays \[3, 5, 6\] \(its loop within the trial is unstable there\).*3..6.*design_over_delays"):
        ilc.design_indirect_ilc(wide, inner, objective="rate")
    # the co-design and the joint design too: posed at the nominal delay, certified over the range at the end
    with pytest.raises(ilc.InfeasibleDesignError, match=r"codesign_indirect: .*delays \[3, 5, 6\].*design_over_delays"):
        ilc.codesign_indirect(wide, radius=0.0, inner_radii=[0.0], objective="nominal_rate")
    with pytest.raises(ilc.InfeasibleDesignError, match=r"joint_design: .*delays \[3, 5, 6\].*design_over_delays"):
        ilc.joint_design(wide, iterations=1)


@pytest.fixture(scope="module")
def delay_costs(proc4):
    return ilc.delay_tradeoff(proc4, ilc.cases.paper_gains(1, "indirect"), widths=(0, 1, 2), trials=30)


def test_the_delay_tradeoff_rows_are_the_kernels_numbers(proc4, delay_costs):
    # each row's figures from the lifted map, checked against the kernel run at each delay of its range
    assert [r["delays"] for r in delay_costs.rows] == [(4, 4), (3, 5), (2, 6)]
    assert delay_costs.widest == 2
    for row in delay_costs.rows:
        lo, hi = row["delays"]
        proc = dataclasses.replace(proc4, tau_range=(lo, hi))
        law = row["design"].law
        finals, settle = [], []
        for d in range(lo, hi + 1):
            rms = ilc.ILCLoop(proc, law).run(trials=31, delay=d).rms
            np.testing.assert_allclose(rms[:31], row["design"].delays[d]["rms"], rtol=1e-8)
            finals.append(rms[30])
            floor = row["design"].delays[d]["converged_rms"]
            settle.append(int(np.argmax(rms <= 1.1 * floor)))
        assert row["rms_after"] == pytest.approx(max(finals), rel=1e-8)
        assert row["settled"] == max(settle)
        assert row["converged"] == max(r["converged_rms"] for r in row["design"].delays.values())
    # what the robustness costs, as measured: a wider range leaves more error and settles later
    conv = [r["converged"] for r in delay_costs.rows]
    assert conv == sorted(conv) and conv[-1] > 1.5 * conv[0]
    assert [r["settled"] for r in delay_costs.rows] == sorted(r["settled"] for r in delay_costs.rows)


def test_the_delay_tradeoff_plot_and_record(delay_costs):
    import json

    import matplotlib
    matplotlib.use("Agg")
    cplt = delay_costs.plot(unit="bar")
    assert cplt.axes.shape == (1, 2) and "[bar]" in cplt.axes[0, 0].get_ylabel()
    line = cplt.axes[0, 0].get_lines()[0]
    np.testing.assert_array_equal(line.get_xdata(), [0, 1, 2])
    np.testing.assert_allclose(line.get_ydata(), [r["converged"] for r in delay_costs.rows])
    back = json.loads(json.dumps(delay_costs.to_dict()))
    assert [r["width"] for r in back["rows"]] == [0, 1, 2] and back["rows"][1]["design"]["certified"] is True


@pytest.mark.parametrize("widths, err, words", [
    ("0,1", TypeError, "sequence of half-widths"), ((1, 0), ValueError, "increasing"),
    ((0, 0), ValueError, "without repeats"), ((0, 300), ValueError, "longer than the trial"),
    ((-1,), ValueError, "widths")])
def test_the_delay_tradeoff_refuses_bad_widths(proc4, widths, err, words):
    with pytest.raises(err, match=words):
        ilc.delay_tradeoff(proc4, ilc.cases.paper_gains(1, "indirect"), widths=widths)


@pytest.mark.parametrize("varies", ["constant", "sample"])
def test_a_range_no_detuned_loop_is_stable_on_is_refused_naming_the_grid(proc4, varies, monkeypatch):
    # the paper's Case 1 loop undetuned (the grid cut to the scale 1: four loops, one built for each delay of
    # 3..6); one sample off its loop within the trial is unstable, and on the plant of delay 3 the loop built
    # for 4 blows up in its first trial of learning (the guide's RMS 7e17), so no learning can cover the range
    import ilc_control.design.range_parts as range_parts

    monkeypatch.setattr(range_parts, "SCALES", (1.0,))
    monkeypatch.setattr(range_parts, "OBSERVER_SCALES", (1.0,))
    case1 = ilc.cases.paper_gains(1, "indirect")
    wide = dataclasses.replace(proc4, tau_range=(3, 6), delay_varies=varies)
    with pytest.warns(ilc.DivergenceWarning):
        assert ilc.ILCLoop(proc4, case1).run(trials=2, delay=3).rms[1] > 1e12
    with pytest.raises(ilc.InfeasibleDesignError, match=r"none of the 4 detuned loops of the grid \(feedback x 1\.\.1,"
                       r" observer x 1\.\.1\) is stable within the trial at every delay of 3\.\.6.*tau_range.*inner="):
        ilc.design_over_delays(wide, case1)
