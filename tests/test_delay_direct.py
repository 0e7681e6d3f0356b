"""The direct law for a delay known only to a range: its learning filter and lead, run as written, and
its design over a range.

The direct law (60) learns its feed-forward, the command less ``Kd1 x_p``; with a filter the update is
``v_k+1 = Q (v_k + Kd2 e_k(t + l) + Kd3 (e_k(t + l + 1) - e_k(t + l)))``. References: the runtime
controller on a plant with its own input register (``Experiment``), and that recursion written out in
learning_by_hand.py on the loop's feed-forward-to-output map ``G_d``.
"""

import dataclasses
import warnings

import numpy as np
import pytest

import ilc_control as ilc
from learning_by_hand import by_hand, range_designs, rms57


@pytest.fixture(scope="module")
def proc4():
    return ilc.cases.injection_molding(tau=4)


@pytest.fixture(scope="module")
def filtered():
    base = ilc.cases.paper_gains(2, "direct")
    return dataclasses.replace(base, Ld=0.3 * base.Ld, Kd1=0.3 * base.Kd1, Kd2=[[0.2]], Kd3=[[0.05]], tau=5,
                               filter_pole=0.5, error_lead=2)


@pytest.fixture(scope="module")
def designs(proc4):
    return range_designs(proc4, ilc.cases.paper_gains(2, "direct"))


def test_the_filtered_direct_law_runs_as_written_on_the_kernels_and_the_experiment(proc4, filtered):
    wide = dataclasses.replace(proc4, tau_range=(3, 6))
    for d in (3, 5, 6):
        ref = by_hand(filtered, proc4, d, 5)
        scale = np.max(np.abs(ref))
        ex = ilc.Experiment(filtered, wide, ilc.add_input_delay(proc4.plant, d), contains_delay=True)
        assert np.max(np.abs(np.asarray(ex.run(5).outputs).reshape(ref.shape) - ref)) <= 1e-10 * scale, d
        serial = np.asarray(ilc.DirectILCLoop(wide, filtered).run(5, delay=d).outputs)
        assert np.max(np.abs(serial.reshape(ref.shape) - ref)) <= 1e-10 * scale, d
        block = ilc.DirectILCLoop(wide, filtered).run(5, delay=d, realisations=40, keep="all")
        assert np.max(np.abs(np.asarray(block.outputs)[-1].reshape(ref.shape) - ref)) <= 1e-10 * scale, d


def test_without_filter_or_lead_the_direct_law_is_the_papers(proc4):
    # the same numbers as before the filter existed: the law (60) is the paper's, its RMS the golden run's
    law = ilc.cases.paper_gains(2, "direct")
    assert not law.filtered
    a = ilc.DirectILCLoop(proc4, law).run(6).rms
    b = rms57(proc4, by_hand(law.with_tau(4), proc4, 4, 6))
    np.testing.assert_allclose(a, b, rtol=1e-9)


def test_the_learning_map_of_the_filtered_direct_law(proc4, filtered):
    # v_k+1 = M v_k + b, M = Q (I - Lambda G_d): the profiles' differences follow M
    M = ilc.analysis.learning_map(proc4, filtered, 6)
    _, vs = by_hand(filtered, proc4, 6, 5, profiles=True)
    for k in (1, 2, 3):
        dv = vs[k + 1] - vs[k]
        assert np.max(np.abs(M @ (vs[k] - vs[k - 1]) - dv)) <= 1e-10 * np.max(np.abs(dv)), k


def test_the_direct_laws_filter_and_lead_are_part_of_the_law(filtered):
    d = filtered.to_dict()
    assert d["filter_pole"] == 0.5 and d["error_lead"] == 2 and d["law"] == "direct"
    assert ilc.law_from_dict(d) == filtered and filtered.filtered
    assert filtered != dataclasses.replace(filtered, error_lead=1)
    old = {k: v for k, v in d.items() if k not in ("filter_pole", "error_lead")}      # saved before
    assert not ilc.law_from_dict(old).filtered
    assert "filter_pole=0.5" in repr(filtered)


@pytest.mark.parametrize("field, value, err, words", [
    ("filter_pole", 1.0, ValueError, "expected a pole in [0, 1)"),
    ("filter_pole", "low", TypeError, "filter_pole"),
    ("error_lead", -1, ValueError, "error_lead")])
def test_bad_direct_filters_and_leads(field, value, err, words):
    with pytest.raises(err, match=words.replace("[", r"\[").replace(")", r"\)")):
        dataclasses.replace(ilc.cases.paper_gains(2, "direct"), **{field: value})


def test_a_filtered_direct_law_has_no_repetitive_form_and_says_so(proc4, filtered):
    with pytest.raises(ValueError, match="no repetitive-process form"):
        filtered.repetitive_form(proc4)
    with pytest.raises(ValueError, match="no repetitive-process form"):
        filtered.learning_gains
    cert = ilc.certify(proc4, filtered.with_tau(4), radius=0.0)
    assert cert.certified and "lifted map" in cert.delays[4].how


# -- the design over a range ----------------------------------------------------------------------

@pytest.mark.parametrize("varies", ["constant", "trial"])
def test_the_direct_range_design_meets_the_targets_on_every_delay(designs, varies):
    # the issue's targets for a range-robust law: no trial's RMS above trial 0's and the RMS after 30
    # trials at most 5 % of trial 0's, for every constant delay of the range, on the kernel
    proc, rd = designs[varies]
    assert isinstance(rd.law, ilc.DirectLaw) and rd.law.filtered and rd.law.tau in range(3, 7)
    assert rd.certificate.certified and sorted(rd.certificate.delays) == [3, 4, 5, 6]
    for d in range(3, 7):
        rms = ilc.DirectILCLoop(proc, rd.law).run(31, delay=d, keep="rms").rms
        assert np.max(rms[1:]) <= rms[0], d
        assert rms[30] <= 0.05 * rms[0], (d, rms[30] / rms[0])
        np.testing.assert_allclose(rd.delays[d]["rms"], rms, rtol=1e-8)
        np.testing.assert_allclose(rms, rms57(proc, by_hand(rd.law, proc, d, 31)), rtol=1e-8)
        # the spectral radius of this non-normal 201 x 201 map moves by 1e-3 with the rounding of its
        # product (measured 7e-4 between this and the design's, the same products on another BLAS thread count): compared at 1e-2
        rho = np.max(np.abs(np.linalg.eigvals(ilc.analysis.learning_map(proc, rd.law, d))))
        assert rd.delays[d]["rho"] == pytest.approx(rho, rel=1e-2) and rho < 1
    if varies == "trial":
        assert all(row["norm"] < 1 for row in rd.delays.values())


def test_the_direct_range_design_on_a_delay_that_changes_between_trials(designs):
    # a random delay each trial: the kernel is the recursion with that trial's G_d, no trial above trial 0
    # (the 5 % target is missed on this sequence, as for the indirect law: measured 5.3 %)
    proc, rd = designs["trial"]
    seq = np.random.default_rng(3).integers(3, 7, size=31)
    rms = ilc.DirectILCLoop(proc, rd.law).run(31, delay=seq, keep="rms").rms
    np.testing.assert_allclose(rms, rms57(proc, by_hand(rd.law, proc, seq, 31)), rtol=1e-8)
    assert np.max(rms[1:]) <= rms[0]


def test_the_papers_direct_law_fails_where_the_range_design_holds(designs):
    proc, _ = designs["constant"]
    cert = ilc.certify(proc, ilc.cases.paper_gains(2, "direct").with_tau(4), radius=0.0)
    assert not cert.certified and cert.delays[4].certified and cert.witness_delay in (3, 5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.DivergenceWarning)
        rms = ilc.DirectILCLoop(proc, ilc.cases.paper_gains(2, "direct").with_tau(4)).run(31, delay=5).rms
    assert not rms[30] < rms[0]                   # diverged (or not finite) one sample off


def test_design_direct_ilc_refuses_a_range_it_does_not_cover(proc4):
    # (60)'s LMIs are posed at the nominal delay: over 3..6 the law is certified at 4 alone
    wide = dataclasses.replace(proc4, tau_range=(3, 6))
    with pytest.raises(ilc.InfeasibleDesignError, match=r"not certified on the delays \[3, 5, 6\].*design_over_delays"):
        ilc.design_direct_ilc(wide)


def test_the_reproductions_direct_range_row_is_the_recursion_written_out(designs):
    # what `reproduce` draws beside the paper's laws (fig. 18) for the direct scheme: the range design of
    # the fixture (the same gains and range) on every delay tau - 3 .. tau + 4, judged by the update written out
    from ilc_control.paper.claims import delay_error
    from ilc_control.paper.delay_errors import OFFSETS, range_key, range_row

    row = range_row(4, 30, "direct")
    proc, rd = designs["constant"]
    assert row["kind"] == "direct" and row["range"] == [3, 6] and row["certified"] and row["design_tau"] == rd.law.tau
    span = dataclasses.replace(proc, tau_range=(4 + OFFSETS[0], 4 + OFFSETS[-1]))
    for d in (4 + o for o in OFFSETS):
        rms = rms57(span, by_hand(rd.law, span, d, 30))
        assert row["runs"][str(d)]["rms_final"] == pytest.approx(rms[-1], rel=1e-8), d
    assert all(row["runs"][str(d)]["tolerates"] for d in range(3, 7))
    said = delay_error({"delay_errors": {"rows": {}, "trials": 30, "ranges": {range_key(4, "direct"): row}}})["measured"]
    assert "a direct law designed over delays 3..6 at tau = 4 tolerates 4 of 4" in said

