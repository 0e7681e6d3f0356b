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
    assert main(["simulate", "--trials", "0", "--out", str(tmp_path)]) == 2


def test_module_entry_point_runs():
    out = subprocess.run([sys.executable, "-m", "ilc_control", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "simulate" in out.stdout
