"""The IEC 61131-3 Structured Text file: one FUNCTION_BLOCK, its state, constants and methods."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .codegen import PUBLIC, _float, _st_name

__all__ = ["files"]

_TYPES = {"int": "DINT", "float": "LREAL"}


def _literal(x: float) -> str:
    return _float(x).replace("e", "E")


def _const(name: str, value: np.ndarray) -> str:
    v = np.asarray(value)
    dims = ", ".join(f"0..{d - 1}" for d in v.shape)
    return f"    {name} : ARRAY[{dims}] OF LREAL := [{', '.join(_literal(x) for x in v.ravel())}];"


def files(code: dict, c: dict[str, Any], fields: list, head: list[str],
          size: Callable[[str, dict], int]) -> dict[str, str]:
    out = ["(*", *(f" * {line}" for line in head), " *)", "FUNCTION_BLOCK ILCController", "VAR"]
    out += [f"    {n} : {f'ARRAY[0..{k - 1}] OF ' if k else ''}{_TYPES[t]};" for n, t, k in fields]
    out += ["END_VAR", "VAR CONSTANT"]
    out += [_const(n, c[n]) for n in sorted(code["used"]) if np.asarray(c[n]).size]
    # the methods follow the block's declaration, as TwinCAT writes them in text and blark parses them
    out += ["END_VAR", "END_FUNCTION_BLOCK", ""]
    for name, fn in code["functions"].items():
        out.append(f"METHOD {'PUBLIC' if name in PUBLIC else 'PRIVATE'} {_st_name(name)} : DINT")
        scalars = [(p, k) for p, k in fn["params"] if not k.startswith(("in[", "out["))]
        arrays = [(p, k) for p, k in fn["params"] if k.startswith(("in[", "out["))]
        if scalars:
            out += ["VAR_INPUT", *(f"    {p} : {_TYPES.get(k, 'LREAL')};" for p, k in scalars), "END_VAR"]
        if arrays:
            # by reference, as the C takes pointers: the profile is too large to copy at each call
            out += ["VAR_IN_OUT", *(f"    {p} : ARRAY[0..{size(k[k.index('[') + 1:-1], c) - 1}] OF LREAL;"
                                    for p, k in arrays), "END_VAR"]
        if fn["locals"]:
            out += ["VAR", *(f"    {n} : {_TYPES.get(t, 'LREAL')};" for n, t in fn["locals"].items()), "END_VAR"]
        out += [*fn["lines"], "END_METHOD", ""]
    return {"ILCController.st": "\n".join(out) + "\n"}
