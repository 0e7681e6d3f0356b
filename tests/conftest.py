import os

import matplotlib

# Figures are drawn off-screen in the suite; set before pyplot is imported anywhere.
os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib.use("Agg")


import json
from pathlib import Path

import pytest


# The property tests draw the same examples on every run unless asked to explore: a suite that fails on a
# plant no earlier run drew would fail a submission at random. ``HYPOTHESIS_PROFILE=explore`` draws new
# ones (the two loops certify now retries in other coordinates, and an H-infinity norm below its frequency
# sweep, were found so; each is kept as a test of its seed).
from hypothesis import settings as _hypothesis_settings

_hypothesis_settings.register_profile("suite", derandomize=True, database=None)
_hypothesis_settings.register_profile("explore", derandomize=False)
_hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "suite"))


def pytest_configure(config):
    """One BLAS thread in each of pytest-xdist's workers: ``w`` workers on ``w`` cores, each with OpenBLAS's
    thread per core, spin ``w * w`` threads on ``w`` cores (beside the labs' kernels). Measured on the 2-core
    machine: a test of 201 x 201 norms and eigenvalues took 2.7 s alone and 34.5 s in the suite. The
    product limits its own pools the same way (``ilc_control._blas``)."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        from ilc_control._blas import single_blas_thread

        single_blas_thread()


@pytest.fixture(scope="session")
def proc():
    """The case study (the injection-molding plant, tau = 4): the ``proc`` of every test module that
    does not define its own."""
    import ilc_control as ilc
    return ilc.cases.injection_molding(tau=4)


@pytest.fixture(scope="session")
def law():
    """The paper's Case 1 indirect law (its published gains), with ``proc``."""
    import ilc_control as ilc
    return ilc.cases.paper_gains(1, "indirect")


@pytest.fixture(scope="session")
def trial_wide():
    """The case study at tau 4 whose delay is drawn each trial from 3..6 (``delay_varies="trial"``): what the
    per-delay learning's tests run."""
    import dataclasses

    import ilc_control as ilc

    return dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6), delay_varies="trial")


@pytest.fixture(scope="session")
def trial_law(trial_wide):
    """The range law of the paper's Case 1 gains over ``trial_wide``."""
    import ilc_control as ilc

    return ilc.design_over_delays(trial_wide, ilc.cases.paper_gains(1, "indirect")).law


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory):
    """One ``reproduce --quick --trials 10`` for the whole suite (it takes a minute or two)."""
    from ilc_control.__main__ import main

    out = tmp_path_factory.mktemp("repro")
    code = main(["reproduce", "--quick", "--out", str(out), "--no-progress", "--trials", "10"])
    return code, out, json.loads((out / "results.json").read_text())


NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


#: measured seconds of each lab on the 2-core machine (2026-12-17), for the order they start in
LAB_SECONDS = {"01": 8, "02": 17, "03": 11, "04": 15, "05": 60, "06": 34, "07": 18, "08": 30}


class _Labs:
    """The labs, executed once for the whole suite (each in its own kernel), whichever of pytest-xdist's
    workers runs them.

    Every worker collects every test, so each would start the labs: measured on the 2-core machine, both
    workers ran all eight (about 190 s of kernel time twice). A lab is therefore claimed by an exclusive
    file in the folder the workers share (pytest's base folder's parent under xdist) and executed by the
    worker that claimed it; the other reads the executed copy that worker writes there.

    :meth:`start` claims and runs them one after the other in the background while the rest of the suite
    runs (the tests that need them run last, :func:`pytest_collection_modifyitems`); a test needing a lab
    no worker has claimed runs it at once beside the background one (two kernels). The longest start
    first.
    """

    #: a lab claimed by a worker that never writes it (killed) fails the tests waiting after this long
    WAIT = 1200

    def __init__(self, tmp_path_factory, shared):
        # the kernels use their inline backend, as in Jupyter: the suite's MPLBACKEND=Agg is not theirs
        self.env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
        # one BLAS thread in each kernel as in the workers (pytest_configure): read when numpy loads, which
        # in a fresh kernel is after this
        self.env["OPENBLAS_NUM_THREADS"] = "1"
        # pytest's factory makes its base folder lazily and not thread-safely (two lab threads asking at
        # once: FileExistsError on popen-gw0): made here, in the main thread, and the labs' folders in it
        # by tempfile, which is
        self.base = tmp_path_factory.getbasetemp()
        self.shared = shared / "labs"
        self.shared.mkdir(parents=True, exist_ok=True)
        self.pool = None
        self.closing = False

    def _file(self, path, kind):
        return self.shared / f"{path.stem}.{kind}"

    def _claim(self, path):
        try:
            os.close(os.open(self._file(path, "claim"), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            return True
        except FileExistsError:
            return False

    def _execute(self, path):
        import time
        import traceback

        import nbformat
        from nbclient import NotebookClient

        import tempfile

        work = tempfile.mkdtemp(prefix=f"{path.stem}-", dir=self.base)
        nb = nbformat.read(path, as_version=4)
        t0 = time.perf_counter()
        try:
            NotebookClient(nb, timeout=180, kernel_name="python3", resources={"metadata": {"path": str(work)}},
                           extra_arguments=["--HistoryManager.enabled=False"]).execute(env=self.env)
        except BaseException:
            # the workers waiting for it fail with this, not a timeout
            self._file(path, "error").write_text(traceback.format_exc())
            raise
        seconds = time.perf_counter() - t0
        # written whole, then renamed: a reader never sees half a notebook
        tmp = self._file(path, "part")
        nbformat.write(nb, tmp)
        tmp.rename(self._file(path, "ipynb"))
        self._file(path, "seconds").write_text(repr(seconds))

    def _background(self):
        for p in sorted(NOTEBOOKS, key=lambda q: -LAB_SECONDS.get(q.stem[:2], 60)):
            if self.closing:
                return
            if self._claim(p):
                try:
                    self._execute(p)
                except BaseException:
                    pass            # said in the error file, to the test that reads the lab

    def start(self):
        from concurrent.futures import ThreadPoolExecutor

        if self.pool is None:
            self.pool = ThreadPoolExecutor(1)
            self.pool.submit(self._background)

    def __call__(self, path):
        import time

        import nbformat

        if self._claim(path):
            self._execute(path)
        t0 = time.monotonic()
        while not self._file(path, "seconds").exists():
            if self._file(path, "error").exists():
                raise RuntimeError(f"lab {path.name} failed:\n{self._file(path, 'error').read_text()}")
            if time.monotonic() - t0 > self.WAIT:
                raise TimeoutError(f"lab {path.name}: claimed, not written in {self.WAIT} s")
            time.sleep(0.2)
        return (nbformat.read(self._file(path, "ipynb"), as_version=4),
                float(self._file(path, "seconds").read_text()))

    def close(self):
        if self.pool is not None:
            self.closing = True     # the lab running is finished (another worker may be waiting for it)
            self.pool.shutdown()


@pytest.fixture(scope="session")
def executed_notebook(tmp_path_factory):
    """Run a lab once for the whole suite: ``executed_notebook(path) -> (notebook, seconds)``.

    The lab tests check what it shows; the documentation site renders the same executed copy.
    """
    # one folder for every worker (pytest-xdist's documented recipe for data shared by the workers)
    base = tmp_path_factory.getbasetemp()
    labs = _Labs(tmp_path_factory, base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base)
    yield labs
    labs.close()


def _needs_labs(item):
    return "executed_notebook" in getattr(item, "fixturenames", ())


def pytest_collection_modifyitems(config, items):
    # the tests that need the labs last, so that the labs run beside the rest of the suite
    labs = [item for item in items if _needs_labs(item)]
    if labs:
        chosen = set(labs)
        items[:] = [item for item in items if item not in chosen] + labs


def pytest_collection_finish(session):
    # after -k / -m have deselected: start the labs in the background only if a test left needs them
    session.config.ilc_labs_wanted = any(_needs_labs(item) for item in session.items)


@pytest.fixture(scope="session", autouse=True)
def _labs_in_the_background(request):
    if getattr(request.config, "ilc_labs_wanted", False):
        request.getfixturevalue("executed_notebook").start()
    yield
