"""The learning filter and lead a law's update may carry, common to the indirect and the direct law.

Both laws learn a profile from trial to trial (the indirect law its set-point, the direct law its
feed-forward, the command less ``Kd1 x_p``). Their paper forms, (23) and (60), update it by a PD term
on the last trial's error. For a plant whose delay is not the law's, the field adds a zero-phase
low-pass ``Q`` over the updated profile and a learning lead (Bristow, Tharayil, Alleyne, IEEE Control
Systems Magazine 26(3), 2006): ``v_k+1 = Q (v_k + PD e_k(t + lead))``. Such a law has no
repetitive-process form; it is judged by its lifted map over a trial
(:mod:`ilc_control.analysis.delay`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from .._validation import as_int, as_real

__all__ = ["FilteredLearning"]


class FilteredLearning:
    """The fields ``filter_pole`` (the pole ``q`` of a first-order low-pass run forward, then backward:
    zero phase, ``Q = F^T F``; 0: none) and ``error_lead`` (the update reads ``e_k(t + lead)``; 0: the
    paper's), declared by each law, checked and carried here."""

    filter_pole: float
    error_lead: int

    def _check_filter(self) -> None:
        q = as_real("filter_pole", self.filter_pole)
        if not 0.0 <= q < 1.0:
            raise ValueError(f"filter_pole: expected a pole in [0, 1) (0: no learning filter), got {self.filter_pole!r}")
        object.__setattr__(self, "filter_pole", q)
        object.__setattr__(self, "error_lead", as_int("error_lead", self.error_lead, minimum=0))

    # first in the law's bases: these wrap the law's own, adding the two fields
    def __eq__(self, other: object) -> bool:
        same = super().__eq__(other)
        if same is not True:
            return same
        assert isinstance(other, FilteredLearning)
        return (self.filter_pole, self.error_lead) == (other.filter_pole, other.error_lead)

    __hash__ = object.__hash__

    def to_dict(self) -> dict[str, Any]:
        return {**super().to_dict(), "filter_pole": self.filter_pole, "error_lead": self.error_lead}  # type: ignore[misc]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Any:
        law = super().from_dict(data)  # type: ignore[misc]
        # absent in laws saved before the learning filter existed: the paper's law
        return replace(law, filter_pole=data.get("filter_pole", 0.0), error_lead=data.get("error_lead", 0))

    @property
    def filtered(self) -> bool:
        """True for a learning filter or lead: the update is not the paper's PD law, it has no repetitive
        process form and is judged by its lifted map over a trial (:mod:`ilc_control.analysis.delay`)."""
        return self.filter_pole != 0.0 or self.error_lead != 0

    def _pd_only(self, what: str) -> None:
        if self.filtered:
            raise ValueError(f"{what}: this law's learning has a filter (pole {self.filter_pole:g}) or a lead"
                             f" ({self.error_lead}), not the paper's PD law: it has no repetitive-process form;"
                             " judge it by its lifted map over a trial (ilc_control.analysis.learning_map, certify)")
