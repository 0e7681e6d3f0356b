"""The law within a cycle exported for the machine's controller: the C compiled and run through ctypes
against Runtime over whole trials, the Structured Text against its golden files, and both against the
one description they come from.

The references are :class:`ilc_control.Runtime` (itself held to the compiled simulation kernels in
test_runtime.py) and, for the description, the same functions run in Python.
"""

import ctypes
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import control as ct
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.deploy.export import constants, python_controller, state_fields

GOLDEN = Path(__file__).parent / "golden"
CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
NUMBER = re.compile(r"(?<![\w.])-?\d+\.\d*(?:[eE][-+]?\d+)?")


def _mimo():
    """A stable 2 x 2 plant and an indirect law with gains of our choosing (the runtime and the export
    do not care whether they were certified: the code must be the same either way)."""
    rng = np.random.default_rng(7)
    A = np.array([[0.6, 0.2, 0.0], [-0.1, 0.5, 0.3], [0.0, 0.1, 0.4]])
    B, C = rng.normal(size=(3, 2)), rng.normal(size=(2, 3))
    proc = ilc.BatchProcess(plant=ct.ss(A, B, C, np.zeros((2, 2)), 1), tau=2, alpha=40,
                            reference=np.vstack([np.ones(41), np.linspace(0, 1, 41)]), name="2x2 test plant")
    law = ilc.IndirectLaw(L=0.3 * rng.normal(size=(3, 2)), K1=0.2 * rng.normal(size=(2, 2)),
                          K2=0.2 * rng.normal(size=(2, 3)), K3=0.3 * np.eye(2), K4=0.05 * np.eye(2),
                          source="hand-picked 2x2 gains")
    return law, proc


CASES = {
    "indirect": lambda: (ilc.cases.paper_gains(1, "indirect"), ilc.cases.injection_molding(tau=4),
                         dict(u_min=-50.0, u_max=50.0)),
    "direct": lambda: (ilc.cases.paper_gains(1, "direct"), ilc.cases.injection_molding(tau=4),
                       dict(u_min=-50.0, u_max=50.0)),
    "indirect_tau10": lambda: (ilc.cases.paper_gains(2, "indirect"), ilc.cases.injection_molding(tau=10), {}),
    "mimo": lambda: (*_mimo(), dict(u_max=[5.0, 3.0])),
}
# every other law of the paper, without limits (Cases 2 and 3 at tau = 4, and the direct law at tau = 10)
for _case, _kind, _tau in ((2, "indirect", 4), (2, "direct", 4), (3, "indirect", 4), (3, "direct", 4),
                           (2, "direct", 10), (3, "indirect", 10), (3, "direct", 10)):
    CASES[f"case{_case}_{_kind}_tau{_tau}"] = (lambda c=_case, k=_kind, t=_tau: (
        ilc.cases.paper_gains(c, k), ilc.cases.injection_molding(tau=t), {}))


class _Compiled:
    """The exported C, compiled with the machine's compiler into a shared library, called by ctypes."""

    def __init__(self, files, c, folder):
        # a folder of its own inside the test's: once (1 run in 6), pytest's fresh tmp_path of the first
        # of these tests was gone when the files were written. The cause (found later): the labs' threads
        # made pytest's base folder at the same time as this test (a worker's given base folder is removed
        # and made again when it exists), mended in conftest; this guard costs nothing and stays
        folder = Path(tempfile.mkdtemp(prefix="ilc-export-", dir=folder if folder.is_dir() else None))
        for name, text in files.items():
            (folder / name).write_text(text)
        lib = folder / "libilc.so"
        out = subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-shared",
                              "-fPIC", "-o", str(lib), str(folder / "ilc_controller.c"), "-lm"],
                             capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        self.lib = ctypes.CDLL(str(lib))
        fields = [(n, ctypes.c_double * k if k else ctypes.c_int) for n, _, k in state_fields(c)]
        self.state = type("ilc_state", (ctypes.Structure,), {"_fields_": fields})()
        self.c = c
        assert self.lib.ilc_init(ctypes.byref(self.state)) == 0

    def begin_cycle(self, profile, feedback):
        early = (ctypes.c_double * (self.c["LEAD"] * self.c["M"] + 1))()
        status = self.lib.ilc_begin_cycle(ctypes.byref(self.state), (ctypes.c_double * profile.size)(*profile),
                                          feedback, early)
        return status, np.array(early[:self.c["LEAD"] * self.c["M"]])

    def step(self, y):
        u = (ctypes.c_double * self.c["M"])()
        status = self.lib.ilc_step(ctypes.byref(self.state), (ctypes.c_double * y.size)(*y), u)
        return status, np.array(u[:])


def _cycles(name, run, trials=3):
    """Runtime and ``run`` (the description in Python, or the compiled C) side by side over whole trials;
    the worst difference of a command relative to the largest command of its trial."""
    law, proc, limits = CASES[name]()
    rt = ilc.Runtime(law, proc, **limits, feedback_trial0=isinstance(law, ilc.DirectLaw))
    other = run(law, proc, limits)
    rng = np.random.default_rng(3)
    worst, biggest = 0.0, 0.0
    for k in range(trials):
        profile = rt.setpoint if rt.kind == "indirect" else rt.feedforward
        feedback = int(rt.kind == "indirect" or rt.trial > 0 or rt.feedback_trial0)
        early = rt.begin_trial()
        status, early_x = other.begin_cycle(np.ascontiguousarray(profile.T).ravel(), feedback)
        assert status == 0
        want, got = [early.ravel()], [early_x]
        for t in range(proc.samples):
            y = proc.reference[..., t].reshape(-1) * (0.5 + 0.1 * k) + rng.normal(size=proc.n_outputs)
            want.append(rt.step(y))
            status, u = other.step(y)
            assert status == 0
            got.append(u)
        rt.end_trial()
        want, got = np.concatenate(want), np.concatenate(got)
        scale = float(np.max(np.abs(want)))
        biggest = max(biggest, scale)
        worst = max(worst, float(np.max(np.abs(want - got))) / scale)
    return worst, biggest


@pytest.mark.parametrize("name", list(CASES))
def test_the_description_run_in_python_is_the_runtime(name):
    class Py:
        def __init__(self, law, proc, limits):
            self.fns, self.s = python_controller(constants(ilc.Runtime(law, proc, **limits)))
            self.c = constants(ilc.Runtime(law, proc, **limits))

        def begin_cycle(self, profile, feedback):
            early = np.zeros(self.c["LEAD"] * self.c["M"] + 1)
            return self.fns["begin_cycle"](self.s, profile, feedback, early), early[:-1]

        def step(self, y):
            u = np.zeros(self.c["M"])
            return self.fns["step"](self.s, y, u), u

    worst, biggest = _cycles(name, Py)
    assert worst < 1e-12 and biggest > 0.1        # commands that are not all nil


@pytest.mark.skipif(CC is None, reason="no C compiler on this machine (cc, gcc or clang) to compile the export")
@pytest.mark.parametrize("name", list(CASES))
def test_the_exported_c_compiled_issues_the_runtimes_commands(name, tmp_path):
    def build(law, proc, limits):
        files = ilc.export_controller(law, proc, "c", **limits, feedback_trial0=isinstance(law, ilc.DirectLaw))
        return _Compiled(files, constants(ilc.Runtime(law, proc, **limits)), tmp_path)

    worst, biggest = _cycles(name, build)
    assert worst < 1e-12 and biggest > 0.1        # commands that are not all nil


@pytest.mark.skipif(CC is None, reason="no C compiler on this machine (cc, gcc or clang) to compile the export")
def test_the_c_fails_safe_as_the_runtime_does(tmp_path):
    law, proc, limits = CASES["indirect"]()
    c = constants(ilc.Runtime(law, proc, **limits))
    m = _Compiled(ilc.export_controller(law, proc, "c", **limits), c, tmp_path)
    assert m.step(np.zeros(1))[0] == 3                      # no cycle begun
    profile = np.zeros(proc.samples)
    assert m.begin_cycle(profile, 1)[0] == 0
    state_before = bytes(m.state)
    assert m.step(np.array([np.nan]))[0] == 2               # a NaN measurement: refused, nothing changed
    assert m.step(np.array([np.inf]))[0] == 2
    assert bytes(m.state) == state_before
    # the sensor glitch of the issue (y = 1e308 at one sample): the next commands overflow; none leaves
    m.begin_cycle(profile, 1)
    codes = []
    for t in range(proc.samples):
        status, u = m.step(np.array([1e308 if t == 50 else 0.0]))
        codes.append(status)
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= 50.0)
        if status:
            break
    assert codes[-1] == 1 and m.step(np.zeros(1))[0] == 3    # the cycle aborted: nothing more is issued


def _statements(text, language):
    """The assignments of each function, their targets spelled alike: what the two exports must share."""
    funcs, name = {}, None
    start = re.compile(r"^(?:static )?int ilc_(\w+)\(" if language == "c" else r"^METHOD \w+ (\w+) :")
    for line in text.splitlines():
        m = start.match(line)
        if m and not line.endswith(";"):
            name = m.group(1).lower() if language == "c" else m.group(1)
            funcs[name] = []
        elif name and (":=" in line if language == "st" else re.match(r"^\s+[\w\->\[\]() *+]+ = ", line)):
            target = line.split(":=" if language == "st" else " = ")[0].strip()
            target = target.replace("s->", "").replace("][", ", ").replace("for (", "for ").replace("FOR ", "for ")
            funcs[name].append(target)
    return funcs


@pytest.mark.parametrize("name", list(CASES))
def test_the_c_and_the_structured_text_make_the_same_assignments(name):
    law, proc, limits = CASES[name]()
    c_text = ilc.export_controller(law, proc, "c", **limits)["ilc_controller.c"]
    st_text = ilc.export_controller(law, proc, "st", **limits)["ILCController.st"]
    in_c, in_st = _statements(c_text, "c"), _statements(st_text, "st")
    names = {"init": "Init", "command": "Command", "advance": "Advance", "begin_cycle": "BeginCycle",
             "step": "Sample"}
    assert set(in_c) == set(names)
    for fn, st_name in names.items():
        st_targets = [t for t in in_st[st_name] if t != st_name]      # ST returns by assigning the name
        assert in_c[fn] == st_targets and len(st_targets) > 0, fn


def _split_numbers(text):
    return NUMBER.sub("#", text), np.array([float(x) for x in NUMBER.findall(text)])


@pytest.mark.parametrize("name", ["indirect", "direct", "mimo"])
def test_the_structured_text_is_its_golden_file(name):
    """Its statements exactly; its numbers to 1e-12 (A^tau and the predictor's matrices are products,
    whose last bit may differ between BLAS kernels)."""
    law, proc, limits = CASES[name]()
    text = ilc.export_controller(law, proc, "st", **limits)["ILCController.st"]
    golden = (GOLDEN / f"{name}.st").read_text()
    shape, numbers = _split_numbers(text)
    want_shape, want_numbers = _split_numbers(golden)
    assert shape == want_shape
    np.testing.assert_allclose(numbers, want_numbers, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("name", ["indirect", "direct"])
def test_the_structured_text_parses_as_iec_61131_3(name):
    """blark (a TwinCAT IEC 61131-3 grammar) reads the export: the block, its state and its methods
    (two laws, which between them take every branch the generator can leave in: 5 s a parse)."""
    from blark import parse_source_code

    law, proc, limits = CASES[name]()
    text = ilc.export_controller(law, proc, "st", **limits)["ILCController.st"]
    result = parse_source_code(text)
    assert result.exception is None, result.exception
    broken = parse_source_code(text.replace(" THEN", " THN", 1))           # the parser can fail
    assert broken.exception is not None
    found = str(result.transform())
    assert "FUNCTION_BLOCK ILCController" in found
    assert all(f"METHOD {kind} {m} : DINT" in found for kind, m in
               (("PUBLIC", "Init"), ("PRIVATE", "Command"), ("PRIVATE", "Advance"), ("PUBLIC", "BeginCycle"),
                ("PUBLIC", "Sample")))


def test_bad_exports_are_clear_errors():
    law, proc = ilc.cases.paper_gains(1, "indirect"), ilc.cases.injection_molding(tau=4)
    with pytest.raises(ValueError, match=r"language: expected one of 'c', 'st', got 'python'"):
        ilc.export_controller(law, proc, "python")
    with pytest.raises(TypeError, match="process: expected a BatchProcess"):
        ilc.export_controller(law, "injection molding", "c")
    with pytest.raises(ValueError, match="u_min: expected a number or 1 numbers"):
        ilc.export_controller(law, proc, "c", u_min=[1.0, 2.0])


def test_the_header_names_the_law_its_delay_and_its_certificate():
    proc = ilc.cases.injection_molding(tau=4)
    design = ilc.design_inner_loop(proc)
    law = ilc.cases.paper_gains(1, "indirect")
    head = ilc.export_controller(law, proc, "c")["ilc_controller.h"]
    assert "designed for tau = 4 samples" in head and "certificate: none given" in head
    assert "#define ILC_T 201" in head and "#define ILC_LEAD 4" in head
    inner = ilc.design_indirect_ilc(proc, design, disturbance="repetitive", objective="rate")
    st_text = ilc.export_controller(inner, proc, "st")["ILCController.st"]
    assert f"certificate: {inner.lmi}, radius {inner.radius:g}" in st_text


def test_a_description_outside_the_subset_is_refused_with_what_is_allowed():
    import ast

    from ilc_control.deploy.export import codegen

    law, proc, limits = CASES["indirect"]()
    c = constants(ilc.Runtime(law, proc, **limits))
    for lang in (codegen._C(c), codegen._ST(c)):
        with pytest.raises(ValueError, match=r"the statement 'while x:' is outside .*for over range"):
            lang.stmt(ast.parse("while x:\n    x = 0").body[0], 1)
        with pytest.raises(ValueError, match=r"the expression 'x \*\* 2' is outside the description's subset"):
            lang.expr(ast.parse("x ** 2", mode="eval").body)
