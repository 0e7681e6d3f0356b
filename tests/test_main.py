import subprocess
import sys

import pytest

from ilc_control.__main__ import main


def test_simulate_prints_rms_and_saves_a_figure(tmp_path, capsys):
    assert main(["simulate", "--case", "1", "--trials", "8", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "indirect: first trial with RMS < 0.1 % of the reference level (0.3): 3" in out
    assert "direct: first trial with RMS < 0.1 % of the reference level (0.3): 6" in out
    fig = tmp_path / "case1_tau4.png"
    assert fig.stat().st_size > 10_000


def test_bad_arguments_exit_non_zero(tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--case", "5"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--trials", "0", "--out", str(tmp_path)])
    assert exc.value.code == 2
    # realisations where nothing is random: said, not silently ignored
    assert main(["simulate", "--realisations", "3", "--out", str(tmp_path)]) == 2


def test_simulate_one_law_over_realisations(tmp_path, capsys):
    import numpy as np
    import ilc_control as ilc

    assert main(["simulate", "--case", "2", "--uncertainty", "repeated", "--realisations", "4", "--trials", "5",
                 "--law", "direct", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "mean of 4 realisations" in out and "RMS indirect" not in out
    # the printed means are the library's own (same seed, same draws)
    res = ilc.DirectILCLoop(ilc.cases.injection_molding(tau=4), ilc.cases.paper_gains(2, "direct")).run(
        5, uncertainty="repeated", realisations=4, seed=0, disturbance="repetitive")
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit() and len(line.split()) == 2]
    np.testing.assert_allclose([float(r[1]) for r in rows], res.rms.mean(axis=0), rtol=1e-5)


def test_module_entry_point_runs():
    out = subprocess.run([sys.executable, "-m", "ilc_control", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "simulate" in out.stdout


def test_cli_checks_its_arguments_before_any_work(tmp_path, capsys):
    # an unwritable output folder is refused before the designs run (no traceback after minutes of work)
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for command in (["reproduce", "--quick", "--no-progress"], ["simulate"]):
        assert main(command + ["--out", str(blocker / "out")]) == 2
        assert "--out" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["simulate", "--seed", "-1"])
    assert "argument --seed: expected a non-negative integer, got -1" in capsys.readouterr().err
    assert main(["simulate", "--kappa", "0.3", "--out", str(tmp_path)]) == 2         # --uncertainty none
    assert "--kappa is used only with --uncertainty fixed" in capsys.readouterr().err
    parser_help = subprocess.run([sys.executable, "-m", "ilc_control", "simulate", "--help"],
                                 capture_output=True, text=True).stdout
    assert "seed of the random draws" in parser_help and "non-repetitive" in parser_help
    for default in ("trials to run (default 30)", "(default both)", "(default none)", "(default 1)"):
        assert default in " ".join(parser_help.split())


# a fresh process after `compile`: every kind of run, then numba's own count of the kernels'
# signatures it had to compile rather than load from the cache (and the range design's search step)
_AFTER_COMPILE = """
import numpy as np, ilc_control as ilc
from ilc_control.sim import kernel, pcg, serial
from numba.core.registry import CPUDispatcher
p4, p0 = ilc.cases.injection_molding(tau=4), ilc.cases.injection_molding(tau=0)
aug = ilc.IndirectLaw(L=np.r_[0.8, -0.4, np.zeros(4)], K1=0.9, K2=np.r_[-0.01, -0.4, np.zeros(4)], K3=0.6,
                      K4=0.4, structure="augmented")
for loop in (ilc.ILCLoop(p4, ilc.cases.paper_gains(3, "indirect")), ilc.DirectILCLoop(p4, ilc.cases.paper_gains(3, "direct")),
             ilc.ILCLoop(p0, ilc.cases.paper_gains(1, "indirect")), ilc.ILCLoop(p4, aug),
             ilc.DirectILCLoop(p4, ilc.cases.paper_gains(2, "direct"), feedback_trial0=True)):
    for M in (None, 2, 3, 300):
        for unc, dist, keep in (("none", None, "all"), ("repeated", "repetitive", "rms"),
                                ("fresh", "nonrepetitive", "last"), ("fixed", "repetitive", "all")):
            loop.run(3, realisations=M, uncertainty=unc, disturbance=dist, keep=keep, seed=1,
                     kappa=0.3 if unc == "fixed" else None)
    if not getattr(loop.law, "augmented", False) and loop.law_name == "indirect":
        loop.run(3, model="delay_free", realisations=5, uncertainty="fresh")
from ilc_control.design import range_rank
G = np.stack([np.tril(np.full((201, 201), 0.01))] * 4)
range_rank._worst_rms((0.3, 0.5, 0.7), np.eye(1), G, np.ones(201), 2, [(0.3, 0), (0.6, 2)])
kernels = [f for mod in (kernel, serial, pcg, range_rank) for f in vars(mod).values() if isinstance(f, CPUDispatcher)]
print(sum(sum(f.stats.cache_misses.values()) for f in kernels),
      sum(sum(f.stats.cache_hits.values()) for f in kernels))
"""


def test_compile_fills_numbas_cache_for_every_later_run(tmp_path):
    env = dict(__import__("os").environ, NUMBA_CACHE_DIR=str(tmp_path))
    out = subprocess.run([sys.executable, "-m", "ilc_control", "compile"], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count(" kernel: ") == 4
    later = subprocess.run([sys.executable, "-c", _AFTER_COMPILE], capture_output=True, text=True, env=env)
    assert later.returncode == 0, later.stderr
    misses, hits = map(int, later.stdout.split())
    assert misses == 0 and hits >= 5


def test_version_and_the_name_the_user_typed():
    from pathlib import Path

    import ilc_control as ilc

    out = subprocess.run([sys.executable, "-m", "ilc_control", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"ilc-control {ilc.__version__}"
    script = Path(sys.executable).parent / "ilc-control"      # the console script pip installs beside python
    assert script.exists()
    helped = subprocess.run([str(script), "--help"], capture_output=True, text=True)
    assert helped.stdout.startswith("usage: ilc-control ")
    helped = subprocess.run([sys.executable, "-m", "ilc_control", "--help"], capture_output=True, text=True)
    assert helped.stdout.startswith("usage: python -m ilc_control ")


def test_sweep_cli_refuses_a_negative_delay(capsys):
    # --tau -3 ran every point as "error" and exited 0
    with pytest.raises(SystemExit) as stop:
        main(["sweep", "--tau", "-3", "--radius", "0.3", "--no-progress"])
    assert stop.value.code == 2 and "delays >= 0" in capsys.readouterr().err


def test_sweep_cli_says_when_no_scheduler_answers(tmp_path, capsys, monkeypatch):
    # --scheduler nonsense:1 printed the OSError traceback of distributed's internals after 30 s
    import distributed

    def no_scheduler(address, timeout=None):
        raise OSError(f"Timed out trying to connect to tcp://{address} after {timeout} s")

    monkeypatch.setattr(distributed, "Client", no_scheduler)
    code = main(["sweep", "--tau", "0", "--radius", "0.3", "--out", str(tmp_path), "--no-progress",
                 "--scheduler", "nonsense:1"])
    err = capsys.readouterr().err
    assert code == 2 and "--scheduler nonsense:1: no dask scheduler answered" in err and "Traceback" not in err
