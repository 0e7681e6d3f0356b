"""`python -m ilc_control reproduce --quick`: files, schema, and verdicts that follow from the numbers."""

import copy
import json
import re

import pytest

import ilc_control as ilc
from ilc_control.paper import claims
from ilc_control.__main__ import main

# one worker for the two modules of the quick reproduction: it is a session fixture, which each worker would run
pytestmark = pytest.mark.xdist_group("reproduce")

SIM_KEYS = {"case", "law", "gains", "tau", "uncertainty", "kappa", "disturbance", "model", "realisations",
            "rms_mean", "rms_min", "rms_max", "trials_to", "final_rms_mean", "final_rms_max", "bounded"}


@pytest.fixture(scope="module")
def run(quick_reproduction):
    return quick_reproduction


def test_exit_code_and_files(run):
    code, out, r = run
    assert code == 0
    assert (out / "report.md").stat().st_size > 2000
    assert len(r["figures"]) == 17
    for f in r["figures"]:
        assert (out / f["file"]).stat().st_size > 5000, f["file"]
        assert f["caption"]


def test_results_schema(run):
    _, _, r = run
    assert r["schema"] == "ilc-control/reproduce/1"
    assert set(r) >= {"schema", "settings", "designs", "paper", "simulations", "claims", "figures",
                      "timings_s", "elapsed_s", "certified"}
    s = r["settings"]
    assert s["trials"] == 10 and s["quick"] is True and s["reference_level"] == 300.0
    assert s["thresholds"] == {"1%": 3.0, "0.1%": 0.3}
    for name in ("case1/indirect", "case1/direct", "case2/indirect", "case2/direct", "case3/indirect",
                 "case3/direct", "inner/nominal", "inner/robust"):
        d = r["designs"][name]
        assert d["certificate"]["holds"] is True and d["certificate"]["margin"] > 0
        assert all(d["checks"].values())
    for key, sim in r["simulations"].items():
        assert set(sim) == SIM_KEYS, key
        assert len(sim["rms_mean"]) == 10
        assert re.fullmatch(r"case[123]/(indirect|direct)/(paper|designed)/tau(4|10)/[a-z0-9.+-]+/(causal|delay_free)", key)
    for c in r["claims"]:
        assert set(c) == {"id", "claim", "paper", "criterion", "measured", "verdict"}
        assert re.fullmatch(r"holds|holds only .+|does not hold", c["verdict"])


def test_pooled_tasks_report_their_work_not_the_wait(run):
    _, _, r = run
    pooled = {k: v for k, v in r["timings_s"].items() if k.startswith(("certified radius", "stabilisability radius"))}
    assert pooled, sorted(r["timings_s"])
    # each is at least one SDP solved in a worker; the wait for a task already done read 0.0
    assert all(v > 0 for v in pooled.values()), pooled


def test_verdicts_follow_from_the_numbers(run):
    _, _, r = run
    assert claims.evaluate(r) == r["claims"]
    by_id = {c["id"]: c["verdict"] for c in r["claims"]}
    assert by_id["case1_three_vs_six"] == "holds"          # ERRATA C6, with the paper's own gains
    assert by_id["gamma_c"] == "does not hold"              # gamma_c >= |C Bd| = 1 > 5.26e-5
    # the verdicts are computed: change a number and the verdict changes with it
    fake = copy.deepcopy(r)
    fake["simulations"]["case1/indirect/paper/tau4/none/causal"]["trials_to"]["0.1%"] = 5
    fake["designs"]["inner/robust"]["gamma_c"] = 5.2622e-5
    fake["designs"]["case3/direct"]["gamma"] = 110.7
    v = {c["id"]: c["verdict"] for c in claims.evaluate(fake)}
    assert v["case1_three_vs_six"] == "does not hold"
    assert v["gamma_c"] == "holds" and v["gamma_d"] == "holds"
    for mode in ("none", "repeated", "fresh", "fixed+0.5", "fixed-0.5"):
        fake["simulations"][f"case2/indirect/paper/tau4/{mode}/causal"].update(final_rms_mean=0.01, bounded=True)
    assert {c["id"]: c["verdict"] for c in claims.evaluate(fake)}["case2_asymptotic"] == "holds"


def test_the_laws_under_a_delay_error(run):
    # the issue's independent re-implementation (plant behind a register, trial 30): Case 1's paper
    # law designed at tau 4 reaches 4.6e37 at d = 3, 9.4e-13 at d = 4, 1.5e30 at d = 5
    _, _, r = run
    table = r["delay_errors"]
    assert table["trials"] == 30 and table["offsets"] == list(range(-3, 5))
    row = table["rows"]["case1/indirect/paper/tau4"]
    assert row["3"]["rms_final"] > 1e30 and row["5"]["rms_final"] > 1e25
    assert row["4"]["rms_final"] < 1e-9 and row["4"]["tolerates"] is True
    assert row["4"]["rms_trial0"] == pytest.approx(248, rel=5e-3)
    by_id = {c["id"]: c["verdict"] for c in r["claims"]}
    assert by_id["delay_error"] == "does not hold"
    fake = copy.deepcopy(r)
    for x in fake["delay_errors"]["rows"].values():
        for cell in x.values():
            cell["tolerates"] = True
    assert {c["id"]: c["verdict"] for c in claims.evaluate(fake)}["delay_error"] == "holds"


def test_the_loop_that_runs_is_judged(run):
    # every certified radius of the causal loop lies below the full-information bound and below the
    # smallest destabilising radius found; the paper's Case 3 law is not certified at tau = 10
    _, _, r = run
    rows = r["certified"]["rows"]
    assert {x["tau"] for x in rows} == {4, 10}
    for x in rows:
        assert x["causal_radius"] <= x["stabilisability_radius"] * (1 + 5e-2)
        if x["destabilising_radius"] is not None:
            assert x["causal_radius"] <= x["destabilising_radius"]
    by_id = {c["id"]: c for c in r["claims"]}
    assert by_id["case3_tau10_certified"]["verdict"] == "does not hold"
    fake = copy.deepcopy(r)
    for x in fake["certified"]["rows"]:
        x["certified_at_0.5"] = True
    assert {c["id"]: c["verdict"] for c in claims.evaluate(fake)}["case3_tau10_certified"] == "holds"


def test_report_has_the_claims_table(run):
    _, out, r = run
    text = (out / "report.md").read_text()
    assert "| claim | paper | measured | verdict |" in text
    for c in r["claims"]:
        assert f"**{c['verdict']}**" in text
    # every row renders with its four cells: a bare | inside a cell (|C Bd|) would cut the row
    rows = [line for line in text.splitlines() if line.startswith("| ") and "**" in line]
    assert len(rows) == len(r["claims"])
    for line in rows:
        assert len(re.split(r"(?<!\\)\|", line.strip())) == 6, line


def test_a_failed_design_exits_non_zero(tmp_path, monkeypatch, capsys):
    import ilc_control.paper.designs as designs

    def broken(*args, **kwargs):
        raise ilc.InfeasibleDesignError("no solution", status="infeasible")

    monkeypatch.setattr(designs, "design_inner_loop", broken)
    assert main(["reproduce", "--quick", "--out", str(tmp_path), "--no-progress"]) == 1
    assert "error: a design failed (infeasible)" in capsys.readouterr().err


def test_every_figure_is_numbered_and_captioned_once(quick_reproduction):
    # figures 8-14 had no "Fig. N:", and report.md printed each caption twice
    _, out, r = quick_reproduction
    report = (out / "report.md").read_text()
    for f in r["figures"]:
        number = int(f["file"][3:5])
        assert f["caption"].startswith(f"Fig. {number}")
        assert report.count(f["caption"]) == 1, f["file"]
