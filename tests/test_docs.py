"""The documentation stands alone: no pointer outside the repository, and every errata label used
anywhere resolves to a section of docs/errata.md."""

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LABEL = re.compile(r"ERRATA ([A-C][0-9]+)")


def _tracked():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:     # an sdist has no git: walk the tree instead
        return [p for p in ROOT.rglob("*") if p.is_file() and ".git" not in p.parts]
    return [ROOT / f for f in out.stdout.split()]


def _texts():
    for path in _tracked():
        if path.suffix in {".py", ".md", ".ipynb", ".cfg", ".toml", ".txt", ".pyi", ""} and path.is_file():
            yield path, path.read_text(errors="replace")


def test_nothing_points_outside_the_repository():
    needle = "../" + "shared"          # split so that this file does not match itself
    bad = [str(p.relative_to(ROOT)) for p, text in _texts() if needle in text or "shared/" + "paper" in text]
    assert not bad, f"files that point outside the repository: {bad}"


def test_every_errata_label_has_its_section():
    errata = (ROOT / "docs" / "errata.md").read_text()
    sections = set(re.findall(r"^### ([A-C][0-9]+)\.", errata, flags=re.M))
    assert {"A1", "A5", "A9", "B1", "B2", "C5", "C6"} <= sections
    used = {m for _, text in _texts() for m in LABEL.findall(text)}
    assert used, "no label found: the search is broken"
    assert used <= sections, f"labels without a section in docs/errata.md: {sorted(used - sections)}"


def test_readme_links_the_documentation():
    readme = (ROOT / "README.md").read_text()
    for page in ("docs/errata.md", "docs/conventions.md", "docs/README.md"):
        assert f"]({page})" in readme and (ROOT / page).exists()


def test_the_tolerances_page_lists_every_tolerance_with_its_value():
    # docs/tolerances.md is the one place listing the numerical thresholds: each row's value is the
    # code's, and a module-level constant that looks like a tolerance is listed (or said here why not)
    import ast
    import importlib
    import re

    root = Path(__file__).parent.parent
    page = (root / "docs" / "tolerances.md").read_text()
    rows = re.findall(r"^\| `([a-z_.]+)\.([A-Z_]+)` \| ([^|]+) \|", page, flags=re.M)
    assert len(rows) >= 25
    for module, name, value in rows:
        actual = getattr(importlib.import_module(f"ilc_control.{module}"), name)
        assert float(actual) == float(value), (module, name, actual, value)
    listed = {f"{m}.{n}" for m, n, _ in rows}
    not_tolerances = {"_progress.DELAY": "said in the page's text", "analysis.radii._BOUND_CACHE_SIZE": "a cache",
                      "paper.delay_errors.DELAY_TRIALS": "a number of trials"}
    looks = re.compile(r"(TOL|MARGIN|CAP|BOUND|LEVEL|EVIDENCE|FACTOR|ITERATIONS|AGREEMENT|ABOVE|BELOW|RATE|SECONDS"
                       r"|DELAY|HALVINGS|LIMIT|RADIUS)")
    package = root / "ilc_control"
    found = set()
    for path in package.rglob("*.py"):
        module = ".".join(path.relative_to(package).with_suffix("").parts)
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
                name = node.targets[0].id
                value = getattr(importlib.import_module(f"ilc_control.{module}"), name, None)
                if (name.isupper() and looks.search(name) and isinstance(value, (int, float))
                        and not isinstance(value, bool)):
                    found.add(f"{module}.{name}")
    missing = found - listed - set(not_tolerances)
    assert not missing, f"tolerances not on docs/tolerances.md: {sorted(missing)}"
