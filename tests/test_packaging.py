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


def _extra(name):
    from setuptools.config.setupcfg import read_configuration

    return read_configuration(str(ROOT / "setup.cfg"))["options"]["extras_require"][name]


# The tools whose new releases can turn a green suite red without a change of ours: mypy 2.5 did
# (three arg-type errors that 2.4 did not report), and the docs build runs with warnings as errors.
CHECKERS = {"mypy", "pytest", "hypothesis", "sphinx", "myst-nb", "numpydoc", "furo", "nbclient", "twine", "pytest-xdist",
            "blark"}


@pytest.mark.parametrize("extra", ["test", "docs"])
def test_checkers_are_bounded_above(extra):
    from packaging.requirements import Requirement

    reqs = [Requirement(r) for r in _extra(extra)]
    unbounded = [str(r) for r in reqs if r.name in CHECKERS and not any(s.operator in ("<", "<=", "==", "~=")
                                                                         for s in r.specifier)]
    assert not unbounded, f"checkers without an upper bound in the {extra} extra: {unbounded}"
    # the installed checker is inside its bound: the suite runs with the release the bound names
    from importlib.metadata import version

    for r in reqs:
        if r.name == "mypy":
            assert r.specifier.contains(version("mypy")), (str(r), version("mypy"))


def test_docs_extra_bounds_agree_with_the_test_extra():
    test = {r.split(">")[0].split("<")[0]: r for r in _extra("test")}
    for r in _extra("docs"):
        assert test[r.split(">")[0].split("<")[0]] == r
