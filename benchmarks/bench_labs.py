"""Seconds each teaching lab takes to run top to bottom (the suite runs them but asserts no time).

Run by hand: ``python benchmarks/bench_labs.py``. Each lab runs in a fresh Jupyter kernel, as a
student's would; the first also pays numba's and PICOS's imports. Beside each, python-control's own
``ct.forced_response`` of a 200-sample trial, timed in the same run, gives the machine's speed.
"""

import os
import tempfile
import time
from pathlib import Path

import control as ct
import nbformat
import numpy as np
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


def main():
    sys_ = ct.ss(np.diag([0.9, 0.5]), [[1.0], [1.0]], [[1.0, 1.0]], 0, 1)
    t0 = time.perf_counter()
    for _ in range(200):
        ct.forced_response(sys_, np.arange(201), np.ones(201))
    ref = (time.perf_counter() - t0) / 200
    print(f"python-control forced_response of a 201-sample trial: {ref * 1e3:.2f} ms (the machine's speed)")
    os.environ.pop("MPLBACKEND", None)
    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        with tempfile.TemporaryDirectory() as work:      # a lab's files (lab 06's sweep store) go here
            t0 = time.perf_counter()
            NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": work}}).execute()
            s = time.perf_counter() - t0
        print(f"{path.stem:<28} {s:6.1f} s  ({s / ref:,.0f} forced responses)", flush=True)


if __name__ == "__main__":
    main()
