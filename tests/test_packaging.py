"""The sdist carries what its tests need, and its metadata renders (twine check)."""

import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sdist(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    # setuptools' own build backend, in this environment: no network, no isolated build env
    code = ("import sys; from setuptools import build_meta; "
            f"print(build_meta.build_sdist({str(out)!r}))")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    return out / res.stdout.strip().splitlines()[-1]


def test_sdist_contains_what_its_tests_need(sdist):
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    need = {"tests/conftest.py", "tests/reference_loops.py", "tests/data/reproduce_quick_trials10.json",
            "notebooks/01_plant_and_delay.ipynb", "notebooks/04_robustness.ipynb", "docs/errata.md",
            "LICENSE", "README.md", "setup.cfg", "pyproject.toml", "ilc_control/py.typed",
            "ilc_control/__init__.pyi", "benchmarks/bench_kernel.py", ".ci/run", "docs/conf.py", "docs/api.rst"}
    assert need <= names, sorted(need - names)
    tracked = subprocess.run(["git", "ls-files", "tests", "notebooks", "docs", "ilc_control"], cwd=ROOT,
                             capture_output=True, text=True).stdout.split()
    assert set(tracked) <= names, sorted(set(tracked) - names)[:10]
    assert not any(n.endswith((".whl", ".pyc")) for n in names)


def test_twine_check_is_clean(sdist):
    res = subprocess.run([sys.executable, "-m", "twine", "check", "--strict", str(sdist)],
                         capture_output=True, text=True)
    assert res.returncode == 0 and "PASSED" in res.stdout, res.stdout + res.stderr
