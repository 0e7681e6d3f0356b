"""The package's architecture, checked: imports only go down the layers, the public surface is
complete and declared, modules stay small."""

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

import ilc_control as ilc

PACKAGE = Path(ilc.__file__).parent

#: the layers, lowest first; a module may import from its own layer or a lower one
LAYERS = [
    {"exceptions", "_validation", "_blas", "_workers", "_jsonl", "_progress"},
    {"plot"},
    {"model"},
    {"laws"},
    {"sim"},
    {"lmi"},
    {"analysis"},
    {"design"},
    {"deploy"},
    {"sweep"},
    {"paper"},
    {"__main__", "__init__", "_cli"},
]
RANK = {part: i for i, layer in enumerate(LAYERS) for part in layer}


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        yield path, ("ilc_control",) + rel.parts


def _imports(path, parts):
    """Every ilc_control module a file imports, at any depth (lazy imports in functions too)."""
    package = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                mod = base + (tuple(node.module.split(".")) if node.module else ())
            else:
                mod = tuple(node.module.split("."))
            names = [a.name for a in node.names]
            if mod[0] == "ilc_control":
                yield from (mod + (n,) for n in names) if len(mod) == 1 else [mod]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("ilc_control"):
                    yield tuple(a.name.split("."))


def _part(mod):
    return mod[1] if len(mod) > 1 else "__init__"


def test_the_layers_cover_every_top_level_part():
    parts = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()
             if (p.suffix == ".py") or (p.is_dir() and (p / "__init__.py").exists())}
    assert parts == set(RANK)


def test_imports_only_go_down():
    bad = []
    for path, parts in _modules():
        me = _part(parts)
        for mod in _imports(path, parts):
            other = _part(mod)
            if other in RANK and RANK[other] > RANK[me]:
                bad.append(f"{'.'.join(parts)} imports {'.'.join(mod)}")
    assert not bad, "\n".join(bad)


def test_the_import_walker_sees_an_upward_import(tmp_path):
    # the check above can fail: a lazy import of the paper layer inside a model module
    f = tmp_path / "x.py"
    f.write_text("def f():\n    from ..paper import cases\n")
    assert list(_imports(f, ("ilc_control", "model", "x"))) == [("ilc_control", "paper")]


def test_modules_stay_small():
    long = [f"{p.relative_to(PACKAGE)}: {n} lines" for p, _ in _modules()
            if (n := len(p.read_text().splitlines())) > 400]
    assert not long, long


def test_every_public_name_resolves_and_all_matches_the_stub():
    for name in ilc.__all__:
        assert getattr(ilc, name) is not None, name
    assert set(ilc.__all__) <= set(dir(ilc))
    stub = ast.parse((PACKAGE / "__init__.pyi").read_text())
    declared = {a.asname or a.name for node in ast.walk(stub) if isinstance(node, ast.ImportFrom)
                for a in node.names}
    assert declared - {"annotations"} == set(ilc.__all__)


def test_the_lazy_table_points_where_the_names_are_defined():
    for name, module in ilc._LAZY.items():
        obj = getattr(importlib.import_module(f"ilc_control.{module}"), name)
        assert obj is getattr(ilc, name)
    for name, module in ilc._SUBMODULES.items():
        assert getattr(ilc, name) is importlib.import_module(f"ilc_control.{module}")


def test_the_old_names_still_work():
    assert ilc.IndirectGains is ilc.IndirectLaw and ilc.DirectGains is ilc.DirectLaw
    assert ilc.cases.paper_gains(1, "indirect").K1[0, 0] == 1.0637


def test_mypy_is_clean():
    # mypy is in the test extra: type hints on the public signatures are checked, not hoped for
    out = subprocess.run([sys.executable, "-m", "mypy", "--ignore-missing-imports", "--no-error-summary",
                          str(PACKAGE)], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def _public_functions():
    """(file, qualified name, node) of every public function and method (numba kernels excepted)."""
    for path, _ in _modules():
        tree = ast.parse(path.read_text())

        def visit(body, prefix, in_class):
            for node in body:
                if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                    yield from visit(node.body, prefix + node.name + ".", True)
                elif isinstance(node, ast.FunctionDef) and (not node.name.startswith("_") or node.name == "__init__"):
                    yield path, prefix + node.name, node, in_class

        yield from visit(tree.body, "", False)


def test_every_public_signature_has_type_hints():
    untyped = []
    for path, name, node, in_class in _public_functions():
        args = node.args.posonlyargs + node.args.args + node.args.kwonlyargs
        if in_class and args and args[0].arg in ("self", "cls"):
            args = args[1:]
        if node.returns is None or any(a.annotation is None for a in args):
            untyped.append(f"{path.relative_to(PACKAGE)}: {name}")
    assert not untyped, untyped


def _all_functions():
    for path, _ in _modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef):
                yield path, node


def test_long_functions_say_why():
    # A function over 60 lines (docstring not counted) carries a comment near its top saying why;
    # the numba kernels are exempt: their length is measured speed (see sim/kernel.py).
    long = []
    for path, node in _all_functions():
        if any("njit" in ast.unparse(d) or "kernel_jit" in ast.unparse(d) for d in node.decorator_list):
            continue
        body = node.body
        doc = ast.get_docstring(node) is not None
        start = body[1].lineno if doc and len(body) > 1 else body[0].lineno
        n = node.end_lineno - start + 1
        if n > 60:
            head = path.read_text().splitlines()[(body[0].end_lineno if doc else node.lineno):start + 4]
            if not any(line.strip().startswith("#") for line in head):
                long.append(f"{path.relative_to(PACKAGE)}: {node.name} ({n} lines)")
    assert not long, long


def _package_imports(path, parts):
    """The ilc_control modules a file imports at run time (at any depth), not those imported for
    annotations under ``if TYPE_CHECKING:``."""
    tree = ast.parse(path.read_text())
    skip = {id(sub) for node in ast.walk(tree) if isinstance(node, ast.If)
            and getattr(node.test, "id", "") == "TYPE_CHECKING" for sub in ast.walk(node)}
    package = parts[:-1]
    for node in ast.walk(tree):
        if id(node) in skip or not isinstance(node, ast.ImportFrom) or not node.level:
            continue
        base = package[:len(package) - node.level + 1]
        mod = base + (tuple(node.module.split(".")) if node.module else ())
        for a in node.names:
            yield mod + (a.name,), mod


def test_no_import_cycles():
    # grid.Sweep.run imported run, which imported grid (and point, grid): the only cycle there was
    modules = {parts: path for path, parts in _modules()}
    names = {p[:-1] if p[-1] == "__init__" else p: p for p in modules}
    graph = {}
    for parts, path in modules.items():
        me = parts[:-1] if parts[-1] == "__init__" else parts
        deps = set()
        for with_name, mod in _package_imports(path, parts):
            target = with_name if with_name in names else mod
            if target in names and target != me and target[-1:] != ("__init__",) and len(target) > 1:
                deps.add(target)
        graph[me] = deps

    def cycle_from(start):
        stack, seen = [(start, (start,))], set()
        while stack:
            node, path = stack.pop()
            for nxt in graph.get(node, ()):
                if nxt == start:
                    return path + (start,)
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, path + (nxt,)))
        return None

    # a package's __init__ re-exports its modules: only module-to-module cycles count
    cycles = [c for m in graph if not any(m == p[:-1] for p in modules if p[-1] == "__init__")
              and (c := cycle_from(m)) and not any(any(x == p[:-1] for p in modules if p[-1] == "__init__")
                                                   for x in c)]
    assert not cycles, [" -> ".join(".".join(x) for x in c) for c in cycles]


def test_every_top_level_name_is_in_its_sub_packages_all():
    # a name the top level exports from a sub-package is exported there too (the public API agrees)
    import importlib

    from ilc_control import _LAZY
    missing = []
    for name, module in _LAZY.items():
        package = module.split(".")[0]
        if package.startswith("_") or "." not in module or module.endswith(f".{name}"):
            continue    # (a function named as its module, paper.reproduce.reproduce: the module would shadow it)
        sub = importlib.import_module(f"ilc_control.{package}")
        if name not in getattr(sub, "__all__", ()) or getattr(sub, name) is not getattr(ilc, name):
            missing.append(f"{package}.{name}")
    assert not missing, missing
