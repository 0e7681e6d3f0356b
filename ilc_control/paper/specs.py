"""What the reproduction simulates, as typed keys: one :class:`SimSpec` per simulation.

The string keys of ``results.json`` (``case2/indirect/paper/tau4/fixed+0.5/causal``) are
made by :attr:`SimSpec.key` and read back by :meth:`SimSpec.from_key`, and nowhere else.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SimSpec", "MODES", "FIGURE_MODE", "DISTURBANCE", "simulation_specs"]

#: uncertainty modes simulated (ERRATA C5): (mode, kappa)
MODES: tuple[tuple[str, float | None], ...] = (
    ("none", None), ("repeated", None), ("fresh", None), ("fixed", 0.5), ("fixed", -0.5))
#: the mode the figures use for Cases 2 and 3: per-sample random kappa, the same on every trial,
#: the only random mode under which the trial-difference model (25) the LMIs certify is exact.
FIGURE_MODE = "repeated"
#: the disturbance of each case of Section 5
DISTURBANCE: dict[int, str | None] = {1: None, 2: "repetitive", 3: "nonrepetitive"}


@dataclass(frozen=True)
class SimSpec:
    """One simulation of the reproduction.

    ``gains`` is ``"paper"`` (the published gains) or ``"designed"`` (the corrected LMIs);
    ``mode`` and ``kappa`` the uncertainty mode (``kappa`` only for ``"fixed"``); ``model``
    ``"causal"`` or ``"delay_free"``.

    Examples
    --------
    >>> from ilc_control.paper.specs import SimSpec
    >>> s = SimSpec(2, "indirect", "paper", 4, "fixed", 0.5)
    >>> s.key
    'case2/indirect/paper/tau4/fixed+0.5/causal'
    >>> SimSpec.from_key(s.key) == s
    True
    """

    case: int
    law: str
    gains: str
    tau: int
    mode: str
    kappa: float | None = None
    model: str = "causal"

    @property
    def mode_id(self) -> str:
        """``"none"``, ``"repeated"``, ``"fresh"`` or ``"fixed+0.5"``."""
        return self.mode if self.kappa is None else f"fixed{self.kappa:+g}"

    @property
    def key(self) -> str:
        return f"case{self.case}/{self.law}/{self.gains}/tau{self.tau}/{self.mode_id}/{self.model}"

    @property
    def disturbance(self) -> str | None:
        return DISTURBANCE[self.case]

    def with_mode(self, mode_id: str) -> SimSpec:
        """The same simulation under another uncertainty mode, given as a :attr:`mode_id`."""
        if mode_id.startswith("fixed"):
            return SimSpec(self.case, self.law, self.gains, self.tau, "fixed", float(mode_id[5:]), self.model)
        return SimSpec(self.case, self.law, self.gains, self.tau, mode_id, None, self.model)

    @classmethod
    def from_key(cls, key: str) -> SimSpec:
        case, law, gains, tau, mode_id, model = key.split("/")
        return cls(int(case[4:]), law, gains, int(tau[3:]), "none", None, model).with_mode(mode_id)


def simulation_specs() -> list[SimSpec]:
    """Every simulation of the reproduction, in the order they run."""
    specs = []
    for law in ("indirect", "direct"):
        for gains in ("paper", "designed"):
            specs.append(SimSpec(1, law, gains, 4, "none"))
            for mode, kappa in MODES:
                specs.append(SimSpec(2, law, gains, 4, mode, kappa))
                for tau in (4, 10):
                    specs.append(SimSpec(3, law, gains, tau, mode, kappa))
        # what the LMI guarantees cover: the delay-free model they certify
        for mode, kappa in (("repeated", None), ("fixed", 0.5)):
            specs.append(SimSpec(2, law, "designed", 4, mode, kappa, "delay_free"))
            specs.append(SimSpec(3, law, "designed", 4, mode, kappa, "delay_free"))
    return specs
