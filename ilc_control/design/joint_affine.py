"""The certificate's matrices of a learning law as affine functions of its gains (:mod:`.joint`'s steps)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..exceptions import DesignError, Status
from ..laws.repetitive import trial_process
from ..model import BatchProcess

__all__ = ["Affine"]


class Affine:
    """The certificate's matrices as affine functions of the flattened gains."""

    KEYS = ("A", "D0", "F", "Xi0", "E", "H")

    def __init__(self, process: BatchProcess, law: Any, names: tuple[str, ...]) -> None:
        self.process, self.law = process, law
        self.names = names
        self.shapes = [np.shape(getattr(law, k)) for k in self.names]
        self.g0 = np.concatenate([np.ravel(getattr(law, k)) for k in self.names]).astype(float)
        self.M0, self.ns = self.matrices(self.g0)
        self.basis = []
        for i in range(self.g0.size):
            Mi, _ = self.matrices(self.g0 + np.eye(self.g0.size)[i])
            self.basis.append({k: Mi[k] - self.M0[k] for k in self.KEYS})
        self._verify()

    def law_at(self, g: np.ndarray, source: str = "") -> Any:
        parts, i = {}, 0
        for name, shape in zip(self.names, self.shapes):
            k = int(np.prod(shape))
            parts[name] = g[i:i + k].reshape(shape)
            i += k
        return dataclasses.replace(self.law, **parts, source=source or self.law.source)

    def matrices(self, g: np.ndarray) -> tuple[dict[str, np.ndarray], int]:
        law = self.law_at(g)
        within = law.uncertain_loop(self.process, "causal", "natural")
        Xi0, E, H, ns = trial_process(law.uncertain_loop(self.process, "causal", "plant"), *law.learning_gains)
        return {"A": within.A, "D0": within.D0, "F": within.F, "Xi0": Xi0, "E": E, "H": H}, ns

    def at(self, dg: np.ndarray) -> dict[str, np.ndarray]:
        return {k: self.M0[k] + sum(d * B[k] for d, B in zip(dg, self.basis)) for k in self.KEYS}

    def _verify(self) -> None:
        """The gains step rests on affinity: checked at a random point, to round-off."""
        dg = np.random.default_rng(0).normal(size=self.g0.size)
        exact, _ = self.matrices(self.g0 + dg)
        predicted = self.at(dg)
        for k in self.KEYS:
            scale = 1.0 + float(np.max(np.abs(exact[k])))
            if np.max(np.abs(exact[k] - predicted[k])) > 1e-9 * scale:
                raise DesignError(f"joint_design: the certificate's {k} is not affine in the gains"
                                  f" {', '.join(self.names)} of this law", status=Status.NOT_AFFINE)

    def moved(self, M: np.ndarray | None, N: np.ndarray | None) -> Any:
        """The same affine matrices in the coordinates the Lyapunov step was solved in: ``z' = M z`` within
        the trial (``A -> M A M^-1``, ``F -> F M^-1``, ``D0 -> M D0``), ``x' = N x`` on the 2D state
        (``Xi0 -> N Xi0 N^-1``, ``H -> H N^-1``, ``E -> N E``); None keeps a part as posed. Each is a
        similarity, so the gains step's LMIs there are those posed, by a congruence, better conditioned."""
        if M is None and N is None:
            return self
        Mi = None if M is None else np.linalg.inv(M)
        Ni = None if N is None else np.linalg.inv(N)

        def move(d: dict[str, np.ndarray]) -> dict[str, np.ndarray]:      # linear: the point and each direction
            out = dict(d)
            if M is not None:
                out["A"], out["F"], out["D0"] = M @ d["A"] @ Mi, d["F"] @ Mi, M @ d["D0"]
            if N is not None:
                out["Xi0"], out["H"], out["E"] = N @ d["Xi0"] @ Ni, d["H"] @ Ni, N @ d["E"]
            return out

        new = object.__new__(Affine)
        new.__dict__.update(self.__dict__)
        new.M0 = move(self.M0)
        new.basis = [move(B) for B in self.basis]
        return new
