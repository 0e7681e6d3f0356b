import os

import matplotlib

# Figures are drawn off-screen in the suite; set before pyplot is imported anywhere.
os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib.use("Agg")


import json
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory):
    """One ``reproduce --quick --trials 10`` for the whole suite (it takes a minute or two)."""
    from ilc_control.__main__ import main

    out = tmp_path_factory.mktemp("repro")
    code = main(["reproduce", "--quick", "--out", str(out), "--no-progress", "--trials", "10"])
    return code, out, json.loads((out / "results.json").read_text())


NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


@pytest.fixture(scope="session")
def executed_notebook(tmp_path_factory):
    """Run a lab once for the whole suite: ``executed_notebook(path) -> (notebook, seconds)``.

    The lab tests check what it shows; the documentation site renders the same executed copy.
    """
    import time

    import nbformat
    from nbclient import NotebookClient

    done: dict = {}

    def run(path):
        if path not in done:
            work = tmp_path_factory.mktemp(path.stem)
            nb = nbformat.read(path, as_version=4)
            # the kernel inherits the environment: let it use its inline backend, as in Jupyter
            backend = os.environ.pop("MPLBACKEND", None)
            try:
                t0 = time.perf_counter()
                NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(work)}},
                               extra_arguments=["--HistoryManager.enabled=False"]).execute()
                done[path] = (nb, time.perf_counter() - t0)
            finally:
                if backend is not None:
                    os.environ["MPLBACKEND"] = backend
        return done[path]

    return run
