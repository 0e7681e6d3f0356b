"""The records of a sweep, as rows, a data frame, or heat maps."""

from __future__ import annotations

from typing import Any

__all__ = ["SweepResult"]


class SweepResult:
    """One record per point: its parameters, and every measure of :data:`ilc_control.sweep.point.MEASURES`.

    ``status`` is ``"designed"``, ``"infeasible"`` (the LMI has no solution: the message says which and
    the solver's status), ``"certificate failed"`` (an answer failed its independent check: the solver's
    solution its re-check, or a design its own checks), ``"numerical failure"`` (the solver broke down on
    every KKT solver tried: nothing is known about the point), ``"refused"`` (the toolbox refuses the
    input) or ``"error"`` (anything else; the sweep goes on). ``certified`` is the certificate of the loop that runs at the point's radius;
    ``converged`` says the mean RMS stays below 1 % of the reference level from ``trials_to_1pct`` on.
    """

    def __init__(self, sweep: Any, records: list[dict]) -> None:
        self.sweep = sweep
        self.records = records

    def __len__(self) -> int:
        return len(self.records)

    def __repr__(self) -> str:
        counts: dict[str, int] = {}
        for r in self.records:
            counts[r["status"]] = counts.get(r["status"], 0) + 1
        shown = ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
        return f"SweepResult({len(self)} of {len(self.sweep)} points: {shown or 'none'})"

    @property
    def complete(self) -> bool:
        """Every point of the sweep has its record."""
        return len(self.records) == len(self.sweep)

    def to_records(self) -> list[dict]:
        """The records as a list of dicts (no extra library needed)."""
        return [dict(r) for r in self.records]

    def to_dataframe(self) -> Any:
        """A ``pandas.DataFrame``, one row per point (``pip install pandas`` or ``ilc-control[sweeps]``)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_dataframe needs pandas: pip install pandas (or ilc-control[sweeps]);"
                              " to_records() needs nothing") from None
        return pd.DataFrame.from_records(self.to_records()).set_index("index")

    def plot(self, *measures: str, x: str = "tau", y: str = "radius", **kwargs: Any) -> Any:
        """Heat maps of measures over two swept parameters, one panel per law: a
        :class:`control.ControlPlot`; see :func:`ilc_control.plot.plot_sweep`."""
        from ..plot import plot_sweep
        return plot_sweep(self, measures or ("certified", "rms_final_mean"), x=x, y=y, **kwargs)
