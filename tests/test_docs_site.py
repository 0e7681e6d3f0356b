"""The documentation site builds with warnings as errors: API reference from the numpydoc docstrings,
the user guide, the errata and the labs rendered with the outputs the suite has just produced."""

import inspect
import os
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

import ilc_control as ilc
from conftest import NOTEBOOKS

ROOT = Path(__file__).resolve().parents[1]

# one worker for the module: each worker would build the site (its fixture) for the tests it gets
pytestmark = pytest.mark.xdist_group("docs_site")


@pytest.fixture(scope="module")
def site(tmp_path_factory, executed_notebook):
    executed = tmp_path_factory.mktemp("executed")
    for path in NOTEBOOKS:
        nbformat.write(executed_notebook(path)[0], executed / path.name)
    html = tmp_path_factory.mktemp("html")
    env = dict(os.environ, ILC_DOCS_NOTEBOOKS=str(executed))
    out = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                          "-D", "nb_execution_mode=off", str(ROOT / "docs"), str(html)],
                         capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    return html


def test_every_public_name_has_its_api_entry(site):
    api = (site / "api.html").read_text()
    names = [n for n in ilc.__all__ if not inspect.ismodule(getattr(ilc, n))]
    aliases = {"IndirectGains", "DirectGains"}          # the same classes as IndirectLaw, DirectLaw
    missing = [n for n in names if n not in aliases and f'id="ilc_control.{n}"' not in api]
    assert not missing, missing
    # the members users call are there, with their numpydoc parameters rendered
    for member in ("ILCLoop.run", "TrialResult.trials_to", "IndirectLaw.closed_loop", "BatchProcess.augmented"):
        assert f'id="ilc_control.{member}"' in api, member
    run = api[api.index('id="ilc_control.ILCLoop.run"'):][:20000]
    assert "Parameters" in run and "keep" in run
    # the modules under the names users type, not their place in the package
    for name in ("cases.injection_molding", "cases.batch_reactor", "metrics.trials_to", "signals.make_disturbance"):
        assert f'id="ilc_control.{name}"' in api, name
    assert "ilc_control.paper.cases" not in api and "ilc_control.sim.metrics" not in api
    # the paper's page has its own title, and long code lines wrap (they ran off the page at 1280 px)
    assert "<title>The paper" in (site / "README.html").read_text()
    assert "pre-wrap" in (site / "_static" / "ilc.css").read_text()


def test_the_labs_are_rendered_with_their_pictures(site):
    for path in NOTEBOOKS:
        page = (site / "labs" / f"{path.stem}.html").read_text()
        images = len(re.findall(r"<img [^>]*src=\"[^\"]*\.png\"", page))
        assert images >= 3, (path.stem, images)
        assert "Learning objectives" in page
        assert "answers checked" not in page        # the checking cell is hidden on the site


def test_the_guide_errata_and_lecturers_guide_are_pages(site):
    index = (site / "index.html").read_text()
    for page in ("guide", "conventions", "errata", "lecturers", "api", "README"):
        assert f'href="{page}.html"' in index, page
    errata = (site / "errata.html").read_text()
    assert "A1. Theorem 1" in errata and "C6. Which claims survive" in errata
