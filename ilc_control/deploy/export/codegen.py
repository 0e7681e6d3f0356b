"""From the one description (:mod:`.description`) to C99 and to IEC 61131-3 Structured Text.

The description's functions are parsed with :mod:`ast` and walked once per language by the same
walker; only the spelling differs (:class:`_C`, :class:`_ST`). Constants (upper-case names) are the
law's: an ``if`` whose test reads constants only is decided here, and the matrices the emitted code
reads are written out in full (``repr`` of each float, so the C and ST literals are the doubles the
Python law holds, bit for bit).
"""

from __future__ import annotations

import ast
import inspect
import re
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from . import description

__all__ = ["FUNCTIONS", "PUBLIC", "parse", "emit"]

#: the description's functions, in the order they are emitted (callees first)
FUNCTIONS = ("init", "command", "advance", "begin_cycle", "step")
#: those the machine's program calls
PUBLIC = ("init", "begin_cycle", "step")


def parse() -> dict[str, ast.FunctionDef]:
    tree = ast.parse(inspect.getsource(description))
    return {f.name: f for f in tree.body if isinstance(f, ast.FunctionDef)}


def _names(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def _is_const(name: str) -> bool:
    return name.isupper() or name in ("True", "False")


class _Lang(ABC):
    """The spelling of one language; subclasses fill it in."""

    ops = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}

    def __init__(self, consts: dict[str, Any]) -> None:
        self.consts = consts
        self.used: set[str] = set()       # the constants the emitted code reads
        self.locals: dict[str, str] = {}

    # -- expressions -------------------------------------------------------------------------------
    def expr(self, e: ast.expr) -> str:
        if isinstance(e, ast.Constant):
            return self.literal(e.value)
        if isinstance(e, ast.Name):
            if _is_const(e.id):
                v = self.consts[e.id]
                if isinstance(v, (bool, int, np.integer)):
                    return self.literal(int(v))
                self.used.add(e.id)
            return e.id
        if isinstance(e, ast.Attribute):          # s.X: the state's field
            return self.field(e.attr)
        if isinstance(e, ast.Subscript):
            base = self.expr(e.value)
            idx = e.slice.elts if isinstance(e.slice, ast.Tuple) else [e.slice]
            return self.index(base, [self.expr(i) for i in idx])
        if isinstance(e, ast.BinOp) and (isinstance(e.op, ast.Mod) or type(e.op) in self.ops):
            if isinstance(e.op, ast.Mod):
                return self.mod(self.expr(e.left), self.expr(e.right))
            return f"({self.expr(e.left)} {self.ops[type(e.op)]} {self.expr(e.right)})"
        if isinstance(e, ast.UnaryOp):
            if isinstance(e.op, ast.Not):
                return self.not_(self.expr(e.operand))
            return f"(-{self.expr(e.operand)})"
        if isinstance(e, ast.Compare):
            (op,), (right,) = e.ops, e.comparators
            return f"({self.expr(e.left)} {self.cmp[type(op)]} {self.expr(right)})"
        if isinstance(e, ast.Call) and isinstance(e.func, ast.Name):
            if e.func.id == "isfinite":
                return self.isfinite(self.expr(e.args[0]))
            return self.call(e.func.id, [self.expr(a) for a in e.args])
        raise ValueError(f"codegen: the expression {ast.unparse(e)!r} is outside the description's subset"
                         " (constants, names, s.FIELD, subscripts, + - * / %, not, comparisons, isfinite, calls)")

    def decided(self, test: ast.expr) -> bool | None:
        """The value of a test on constants only (decided when the code is generated), else None."""
        if all(_is_const(n) for n in _names(test)):
            return bool(eval(compile(ast.Expression(test), "<test>", "eval"), {}, dict(self.consts)))
        return None

    # -- statements --------------------------------------------------------------------------------
    def body(self, stmts: list[ast.stmt], depth: int) -> list[str]:
        out: list[str] = []
        for st in stmts:
            out += self.stmt(st, depth)
        return out

    def stmt(self, st: ast.stmt, depth: int) -> list[str]:
        pad = "    " * depth
        if isinstance(st, ast.Expr) and isinstance(st.value, ast.Constant):
            return []                               # a docstring
        if isinstance(st, ast.AnnAssign):
            assert isinstance(st.target, ast.Name) and st.value is not None
            self.locals[st.target.id] = st.annotation.id if isinstance(st.annotation, ast.Name) else "float"
            return [pad + self.assign(st.target.id, self.expr(st.value))]
        if isinstance(st, ast.Assign):
            (target,) = st.targets
            if isinstance(target, ast.Name) and target.id not in self.locals:
                self.locals[target.id] = "int"
            if isinstance(st.value, ast.Call) and isinstance(st.value.func, ast.Name) \
                    and st.value.func.id in FUNCTIONS:
                args = [self.expr(a) for a in st.value.args[1:]]      # the state is passed implicitly
                return [pad + self.assign(self.expr(target), self.call(st.value.func.id, args))]
            return [pad + self.assign(self.expr(target), self.expr(st.value))]
        if isinstance(st, ast.If):
            known = self.decided(st.test)
            if known is not None:
                return self.body(st.body if known else st.orelse, depth)
            then = self.body(st.body, depth + 1)
            other = self.body(st.orelse, depth + 1) if st.orelse else []
            return self.if_(pad, self.expr(st.test), then, other)
        if isinstance(st, ast.For):
            assert isinstance(st.target, ast.Name) and isinstance(st.iter, ast.Call)
            args = [self.expr(a) for a in st.iter.args]
            lo, hi = ("0", args[0]) if len(args) == 1 else args
            self.locals.setdefault(st.target.id, "int")
            return self.for_(pad, st.target.id, lo, hi, self.body(st.body, depth + 1))
        if isinstance(st, ast.Return):
            assert st.value is not None
            return [pad + x for x in self.return_(self.expr(st.value))]
        raise ValueError(f"codegen: the statement {ast.unparse(st).splitlines()[0]!r} is outside the description's"
                         " subset (annotated and plain assignments, if/else, for over range, return)")

    # the spelling, per language (each subclass gives all of it)
    cmp: dict = {}

    @abstractmethod
    def literal(self, v: Any) -> str: ...
    @abstractmethod
    def field(self, name: str) -> str: ...
    @abstractmethod
    def index(self, base: str, idx: list[str]) -> str: ...
    @abstractmethod
    def mod(self, a: str, b: str) -> str: ...
    @abstractmethod
    def not_(self, a: str) -> str: ...
    @abstractmethod
    def isfinite(self, a: str) -> str: ...
    @abstractmethod
    def call(self, name: str, args: list[str]) -> str: ...
    @abstractmethod
    def assign(self, target: str, value: str) -> str: ...
    @abstractmethod
    def if_(self, pad: str, test: str, then: list[str], other: list[str]) -> list[str]: ...
    @abstractmethod
    def for_(self, pad: str, var: str, lo: str, hi: str, body: list[str]) -> list[str]: ...
    @abstractmethod
    def return_(self, value: str) -> list[str]: ...


def _float(v: float) -> str:
    text = repr(float(v))
    return text if ("e" in text or "." in text or "n" in text) else text + ".0"


class _C(_Lang):
    cmp = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}

    def literal(self, v: Any) -> str:
        return str(int(v)) if isinstance(v, (bool, int)) else _float(v)

    def field(self, name: str) -> str:
        return f"s->{name}"

    def index(self, base: str, idx: list[str]) -> str:
        return base + "".join(f"[{i}]" for i in idx)

    def mod(self, a: str, b: str) -> str:
        return f"({a} % {b})"

    def not_(self, a: str) -> str:
        return f"(!{a})"

    def isfinite(self, a: str) -> str:
        return f"isfinite({a})"

    def call(self, name: str, args: list[str]) -> str:
        return f"{self.prefix}{name}({', '.join(['s', *args])})"

    def assign(self, target: str, value: str) -> str:
        return f"{target} = {value};"

    def if_(self, pad: str, test: str, then: list[str], other: list[str]) -> list[str]:
        out = [f"{pad}if {test if test.startswith('(') else '(' + test + ')'} {{", *then]
        return out + ([f"{pad}}} else {{", *other, f"{pad}}}"] if other else [f"{pad}}}"])

    def for_(self, pad: str, var: str, lo: str, hi: str, body: list[str]) -> list[str]:
        return [f"{pad}for ({var} = {lo}; {var} < {hi}; {var}++) {{", *body, f"{pad}}}"]

    def return_(self, value: str) -> list[str]:
        return [f"return {value};"]

    prefix = "ilc_"


class _ST(_Lang):
    cmp = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "=", ast.NotEq: "<>"}

    def literal(self, v: Any) -> str:
        if isinstance(v, (bool, int)):
            return str(int(v))
        return _float(v).replace("e", "E")

    def field(self, name: str) -> str:
        return name

    def index(self, base: str, idx: list[str]) -> str:
        return f"{base}[{', '.join(idx)}]"

    def mod(self, a: str, b: str) -> str:
        return f"({a} MOD {b})"

    def not_(self, a: str) -> str:
        return f"(NOT {a})"

    def isfinite(self, a: str) -> str:
        # IEC 61131-3 has no isfinite: NaN is not equal to itself, an infinity is past the largest LREAL
        return f"(({a} = {a}) AND (ABS({a}) <= 1.7976931348623157E308))"

    def call(self, name: str, args: list[str]) -> str:
        return f"{_st_name(name)}({', '.join(args)})"

    def assign(self, target: str, value: str) -> str:
        return f"{target} := {value};"

    def if_(self, pad: str, test: str, then: list[str], other: list[str]) -> list[str]:
        out = [f"{pad}IF {test} THEN", *then]
        return out + ([f"{pad}ELSE", *other] if other else []) + [f"{pad}END_IF;"]

    def for_(self, pad: str, var: str, lo: str, hi: str, body: list[str]) -> list[str]:
        return [f"{pad}FOR {var} := {lo} TO {hi} - 1 DO", *body, f"{pad}END_FOR;"]

    def return_(self, value: str) -> list[str]:
        return [f"{self.current} := {value};", "RETURN;"]

    current = ""


def _st_name(name: str) -> str:
    # STEP is a keyword of IEC 61131-3 (sequential function charts): the sample's method is Sample
    return "Sample" if name == "step" else "".join(w.capitalize() for w in name.split("_"))


def emit(language: str, consts: dict[str, Any]) -> dict[str, Any]:
    """Walk every function of the description for ``language`` ("c" or "st"): per function its
    parameters, locals and body lines, and the constants the code reads."""
    lang: _Lang = _C(consts) if language == "c" else _ST(consts)
    out: dict[str, Any] = {"functions": {}, "used": lang.used}
    for name, fn in parse().items():
        lang.locals = {}
        if isinstance(lang, _ST):
            lang.current = _st_name(name)
        params = []
        for a in fn.args.args[1:]:                  # the first is the state
            ann = a.annotation
            kind = ann.value if isinstance(ann, ast.Constant) else (ann.id if isinstance(ann, ast.Name) else "float")
            params.append((a.arg, kind))
        lines = lang.body(fn.body, 1)
        declared = {p for p, _ in params}
        text = "\n".join(lines)
        used = {k: v for k, v in lang.locals.items()       # a local only the branches not taken read goes
                if k not in declared and re.search(rf"\b{k}\b", text)}
        out["functions"][name] = {"params": params, "lines": lines, "locals": used}
    return out
