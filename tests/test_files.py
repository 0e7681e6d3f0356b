"""Your own plant on the command line: a process as a JSON file (or ``module:factory``), a saved law, the
``certify`` command, and every error as one line with a non-zero exit."""

import dataclasses
import json
import sys

import control as ct
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.__main__ import main
from ilc_control.model.files import load_process


def test_a_process_survives_its_file(tmp_path):
    proc = dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6), delay_varies="trial")
    path = tmp_path / "proc.json"
    path.write_text(json.dumps(proc.to_dict()))
    back = load_process(str(path))
    for f in ("A", "B", "C", "Bd", "reference"):
        np.testing.assert_array_equal(getattr(back, f), getattr(proc, f))
    assert (back.tau, back.alpha, back.tau_range, back.delay_varies, back.name) == (4, 200, (3, 6), "trial", proc.name)
    assert back.plant.dt == proc.plant.dt and back.radius == proc.radius
    np.testing.assert_array_equal(back.uncertainty.Fb, proc.uncertainty.Fb)
    assert (back.disturbance_amplitude, back.disturbance_bound) == (proc.disturbance_amplitude, proc.disturbance_bound)
    # the same numbers come out of the same law on it
    law = ilc.cases.paper_gains(2, "indirect")
    np.testing.assert_array_equal(ilc.ILCLoop(back, law).run(3).rms, ilc.ILCLoop(proc, law).run(3).rms)


def test_a_process_from_a_factory(tmp_path, monkeypatch):
    (tmp_path / "myplant.py").write_text(
        "import ilc_control as ilc\ndef make():\n    return ilc.cases.injection_molding(tau=6)\n"
        "def wrong():\n    return 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert load_process("myplant:make").tau == 6
    with pytest.raises(TypeError, match="returned a int, expected a BatchProcess"):
        load_process("myplant:wrong")
    with pytest.raises(ValueError, match="cannot import"):
        load_process("myplant:nothing")
    sys.modules.pop("myplant", None)


@pytest.mark.parametrize("data, err, words", [
    ([1, 2], TypeError, "expected a dict"),
    ({"schema": "other"}, ValueError, "expected schema"),
    ({"schema": "ilc-control/process/1", "A": [[0.5]]}, ValueError, "missing B, C, Bd, tau, alpha, reference"),
    ({"schema": "ilc-control/process/1", "A": [[0.5]], "B": [[1.0]], "C": [[1.0, 2.0]], "Bd": [[0.0]], "tau": 1,
      "alpha": 10, "reference": [1.0] * 11}, ilc.DimensionError, "do not make a state-space plant")])
def test_bad_process_files(data, err, words):
    with pytest.raises(err, match=words):
        ilc.BatchProcess.from_dict(data)


def test_certify_on_the_command_line(tmp_path, capsys):
    proc = ilc.cases.injection_molding(tau=4)
    ppath, lpath = tmp_path / "p.json", tmp_path / "law.json"
    ppath.write_text(json.dumps(proc.to_dict()))
    law = ilc.cases.paper_gains(1, "indirect").with_tau(4)
    lpath.write_text(json.dumps(law.to_dict()))
    assert main(["certify", "--process", str(ppath), "--law", str(lpath), "--radius", "0"]) == 0
    out = capsys.readouterr().out
    assert "CERTIFIED" in out and "delay margin: 4..4" in out and "H-infinity" not in out
    # the level only when asked, the library's own (python-control's peak of d -> y lies under it)
    assert main(["certify", "--process", str(ppath), "--law", str(lpath), "--radius", "0", "--no-margin",
                 "--level"]) == 0
    printed = float(capsys.readouterr().out.split("H-infinity level d -> y at the law's delay: ")[1].split()[0])
    gamma = ilc.certify(proc, law, radius=0.0).gamma
    assert printed == pytest.approx(gamma, rel=1e-5)
    nominal = law.uncertain_loop(proc).statespace(0.0)[0, 1]
    assert np.max(np.abs(ct.frequency_response(nominal, np.linspace(1e-4, np.pi, 2000)).complex)) <= printed
    # over a range the same law is not (the loop within the trial is unstable one sample off): exit 1
    assert main(["certify", "--process", str(ppath), "--law", str(lpath), "--radius", "0", "--tau-range", "3:5",
                 "--no-margin"]) == 1
    out = capsys.readouterr().out
    assert "NOT certified" in out and "delay   3:" in out and "delay   5:" in out
    # the same verdicts as the library's
    cert = ilc.certify(dataclasses.replace(proc, tau_range=(3, 5)), law, radius=0.0)
    assert [v.certified for _, v in sorted(cert.delays.items())] == [False, True, False]
    # a delay moving within the trial: the paper's direct law's witness sequence printed, the library's own
    direct = tmp_path / "direct.json"
    direct.write_text(json.dumps(ilc.cases.paper_gains(2, "direct").with_tau(4).to_dict()))
    assert main(["certify", "--process", str(ppath), "--law", str(direct), "--radius", "0", "--tau-range", "3:5",
                 "--varies", "sample", "--no-margin"]) == 1
    line = next(x for x in capsys.readouterr().out.splitlines() if "witness delay sequence" in x)
    moving = ilc.certify(dataclasses.replace(proc, tau_range=(3, 5), delay_varies="sample"),
                         ilc.cases.paper_gains(2, "direct").with_tau(4), radius=0.0)
    assert [int(x) for x in line.split(": ", 1)[1].split()] == list(moving.witness_sequence)


def test_every_error_is_one_line_and_a_non_zero_exit(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    for argv, words in ((["certify", "--process", str(bad)], "not JSON"),
                        (["certify", "--law", str(tmp_path / "none.json")], "cannot read it"),
                        (["certify", "--process", "nomodule_xyz:make"], "cannot import"),
                        (["certify", "--tau-range", "a:b"], "expected lo:hi")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and words in err and len(err.strip().splitlines()) == 1, err


def test_the_sweep_refuses_a_delay_longer_than_the_trial_before_any_work(tmp_path, capsys):
    # the case study's trial is alpha = 200 samples; before, every point was an error record and the exit 0
    assert main(["sweep", "--tau", "250", "--radius", "0.1", "--out", str(tmp_path / "s"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "delays [250] are longer than the trial (alpha = 200 samples)" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "s" / "sweep.jsonl").exists()


def test_simulate_with_too_many_trials_is_one_line(capsys, tmp_path):
    assert main(["simulate", "--trials", "1000000000", "--law", "indirect", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: TooLargeError:") and len(err.strip().splitlines()) == 1


def test_bd_is_optional(tmp_path):
    # the guide's "optionally a disturbance input": without Bd the process has a zero one, and runs as the
    # same process with an explicit zero column
    plant = ilc.plant_from_tf([0, 1.239, -0.9282], [1, -1.607, 0.6086])
    bare = ilc.BatchProcess(plant=plant, tau=4, alpha=200, reference=300 * np.ones(201))
    zero = ilc.BatchProcess(plant=plant, tau=4, alpha=200, reference=300 * np.ones(201), Bd=np.zeros((2, 1)))
    np.testing.assert_array_equal(bare.Bd, np.zeros((2, 1)))
    law = ilc.cases.paper_gains(1, "indirect")
    np.testing.assert_array_equal(ilc.ILCLoop(bare, law).run(3).rms, ilc.ILCLoop(zero, law).run(3).rms)
    path = tmp_path / "bare.json"
    path.write_text(json.dumps(bare.to_dict()))
    np.testing.assert_array_equal(load_process(str(path)).Bd, bare.Bd)


def test_simulate_your_own_law_on_your_own_process(tmp_path, capsys):
    # the law saved, the process saved: the RMS printed is ILCLoop's on the same objects
    proc = ilc.cases.injection_molding(tau=6)
    law = ilc.cases.paper_gains(2, "indirect")
    (tmp_path / "p.json").write_text(json.dumps(proc.to_dict()))
    (tmp_path / "mine.json").write_text(json.dumps(law.to_dict()))
    assert main(["simulate", "--process", str(tmp_path / "p.json"), "--law-file", str(tmp_path / "mine.json"),
                 "--trials", "5", "--disturbance", "repetitive", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    rms = ilc.ILCLoop(proc, law).run(5, disturbance="repetitive").rms
    rows = [line.split() for line in out.splitlines() if line.split()[:1] and line.split()[0].isdigit()]
    np.testing.assert_allclose([float(r[1]) for r in rows], rms, rtol=1e-5)
    assert "mine.json on injection" in out and (tmp_path / "mine_tau6.png").stat().st_size > 5000


def test_sweep_takes_your_own_process(tmp_path, capsys):
    # a process file: the sweep runs its points at the delays asked for (and at its own without --tau)
    proc = dataclasses.replace(ilc.cases.injection_molding(tau=4), name="my nozzle")
    (tmp_path / "p.json").write_text(json.dumps(proc.to_dict()))
    args = ["sweep", "--process", str(tmp_path / "p.json"), "--radius", "0.1", "--laws", "indirect",
            "--realisations", "2", "--trials", "3", "--workers", "1", "--no-progress"]
    assert main(args + ["--tau", "2,4", "--out", str(tmp_path / "a")]) == 0
    recs = [json.loads(x) for x in (tmp_path / "a" / "sweep.jsonl").read_text().splitlines()[1:]]
    assert [r["tau"] for r in recs] == [2, 4] and all(r["status"] == "designed" for r in recs)
    # the same numbers as the sweep of the same process in code
    same = ilc.Sweep(ilc.cases.injection_molding, tau=[2, 4], radius=[0.1], realisations=2, trials=3).run(
        workers=1, progress=False)
    assert [r["rms_final_mean"] for r in recs] == [r["rms_final_mean"] for r in same.records]
    assert main(args + ["--out", str(tmp_path / "b")]) == 0
    assert [json.loads(x)["tau"] for x in (tmp_path / "b" / "sweep.jsonl").read_text().splitlines()[1:]] == [4]
    # a delay longer than this process's trial, and a file that is not one, are one-line errors
    assert main(args + ["--tau", "250", "--out", str(tmp_path / "c")]) == 2
    (tmp_path / "bad.json").write_text("{")
    assert main(args[:2] + [str(tmp_path / "bad.json")] + args[3:] + ["--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert "--tau: delays [250] are longer than the trial (alpha = 200 samples)" in err and "not JSON" in err
