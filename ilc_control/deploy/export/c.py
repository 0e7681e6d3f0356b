"""The C99 files: one header (sizes, the state struct, the public functions) and one source."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .codegen import PUBLIC, _float

__all__ = ["files"]

_TYPES = {"int": "int", "float": "double"}


def _array(name: str, value: np.ndarray) -> str:
    v = np.atleast_2d(value)
    rows = ",\n    ".join("{" + ", ".join(_float(x) for x in row) + "}" for row in v)
    return f"static const double {name}[{v.shape[0]}][{v.shape[1]}] = {{\n    {rows}\n}};"


def _vector(name: str, value: np.ndarray) -> str:
    return f"static const double {name}[{value.size}] = {{{', '.join(_float(x) for x in value.ravel())}}};"


def _param(name: str, kind: str) -> str:
    if kind.startswith("in["):
        return f"const double *{name}"
    if kind.startswith("out["):
        return f"double *{name}"
    return f"{_TYPES.get(kind, 'double')} {name}"


def _signature(name: str, fn: dict) -> str:
    params = ", ".join(["ilc_state *s", *(_param(p, k) for p, k in fn["params"])])
    return f"int ilc_{name}({params})"


def files(code: dict, c: dict[str, Any], fields: list, head: list[str],
          size: Callable[[str, dict], int]) -> dict[str, str]:
    comment = "/*\n" + "".join(f" * {line}\n" for line in head) + " */\n"
    struct = "\n".join(f"    {_TYPES[t]} {n}{f'[{k}]' if k else ''};" for n, t, k in fields)
    defines = "\n".join(f"#define ILC_{k} {c[k]}" for k in ("N", "M", "P", "T", "TAU", "LEAD"))
    fns = code["functions"]
    header = (f"{comment}#ifndef ILC_CONTROLLER_H\n#define ILC_CONTROLLER_H\n\n{defines}\n"
              f"#define ILC_PROFILE {c['T'] * c['PW']}  /* the profile's length: T x {'m' if c['DIRECT'] else 'p'} */\n\n"
              f"typedef struct {{\n{struct}\n}} ilc_state;\n\n"
              + "".join(f"{_signature(n, fns[n])};\n" for n in PUBLIC) + "\n#endif\n")
    consts = []
    for name in sorted(code["used"]):
        v = np.asarray(c[name])
        if v.size:
            consts.append(_vector(name, v) if name in ("UMIN", "UMAX") else _array(name, v))
    body = []
    for name, fn in fns.items():
        decl = [f"    {_TYPES.get(t, 'double')} {n};" for n, t in fn["locals"].items()]
        static = "" if name in PUBLIC else "static "
        body.append(f"{static}{_signature(name, fn)}\n{{\n" + "\n".join(decl + fn["lines"]) + "\n}\n")
    source = (f"{comment}#include <math.h>\n#include \"ilc_controller.h\"\n\n" + "\n".join(consts) + "\n\n"
              + "\n".join(f"static {_signature(n, fns[n])};" for n in fns if n not in PUBLIC) + "\n\n"
              + "\n".join(body))
    return {"ilc_controller.h": header, "ilc_controller.c": source}
