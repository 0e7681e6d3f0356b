"""A runtime's learning state between trials, as JSON-ready data, and the runtime resumed from it."""

from __future__ import annotations

import json
from typing import Any

from .._validation import as_int, as_matrix, choice
from ..laws import law_from_dict

__all__ = ["STATE_SCHEMA", "runtime_state", "runtime_from_state"]

#: the version of the state's layout
STATE_SCHEMA = 1


def runtime_state(rt: Any) -> dict[str, Any]:
    """:meth:`Runtime.state`."""
    if rt.t is not None:
        raise RuntimeError(f"state: trial {rt.trial} is running; the state is saved between trials")
    data: dict[str, Any] = {
        "schema": STATE_SCHEMA, "kind": rt.kind, "law": rt.law.to_dict(), "process": rt.fingerprint,
        "trial": rt.trial, "rms": list(rt._rms), "errors": rt._e.tolist(),
        "commands": rt._hist_done.tolist(), "feedback_trial0": rt.feedback_trial0,
        "u_min": None if rt.u_min is None else rt.u_min.tolist(),
        "u_max": None if rt.u_max is None else rt.u_max.tolist()}
    rt._steps.save(data)
    return data


def runtime_from_state(cls: Any, state: Any, process: Any) -> Any:
    """:meth:`Runtime.from_state`."""
    if isinstance(state, (str, bytes)):
        state = json.loads(state)
    if not isinstance(state, dict):
        raise TypeError(f"state: expected a dict or its JSON text, got {type(state).__name__}")
    if state.get("schema") != STATE_SCHEMA:
        raise ValueError(f"state: expected schema {STATE_SCHEMA}, got {state.get('schema')!r}")
    missing = [k for k in ("law", "kind", "process", "trial", "rms", "errors", "commands") if k not in state]
    if missing:
        raise ValueError(f"state: missing {', '.join(missing)}")
    rt = cls(law_from_dict(state["law"]), process, u_min=state.get("u_min"), u_max=state.get("u_max"),
             feedback_trial0=bool(state.get("feedback_trial0", False)))
    if state.get("process") != rt.fingerprint:
        raise ValueError("state: saved for another process (plant, delay, trial length or reference differ:"
                         f" fingerprint {state.get('process')!r}, this one {rt.fingerprint!r})")
    choice("state['kind']", state.get("kind"), (rt.kind,))
    rt.trial = as_int("state['trial']", state["trial"], minimum=0)
    rms = state["rms"]
    if not isinstance(rms, list) or len(rms) != rt.trial:
        raise ValueError(f"state['rms']: expected the RMS of the {rt.trial} trials done, got"
                         f" {len(rms) if isinstance(rms, list) else type(rms).__name__}")
    rt._rms = [float(v) for v in rms]
    rt._e = as_matrix("state['errors']", state["errors"], (rt.T, rt.p)).copy()
    rt._hist_done = as_matrix("state['commands']", state["commands"], (rt.T, rt.m)).copy()
    rt._steps.restore(state)
    return rt
