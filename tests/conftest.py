import os

import matplotlib

# Figures are drawn off-screen in the suite; set before pyplot is imported anywhere.
os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib.use("Agg")


import json

import pytest


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory):
    """One ``reproduce --quick --trials 10`` for the whole suite (it takes a minute or two)."""
    from ilc_control.__main__ import main

    out = tmp_path_factory.mktemp("repro")
    code = main(["reproduce", "--quick", "--out", str(out), "--no-progress", "--trials", "10"])
    return code, out, json.loads((out / "results.json").read_text())
