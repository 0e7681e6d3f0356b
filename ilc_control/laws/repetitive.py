"""The trial-to-trial dynamics of a law as a discrete linear repetitive process (28) / (63).

``eta_k+1(t+1) = A eta_k+1(t) + B e_k(t) + Bw dd_k+1(t)``,
``e_k+1(t) = C eta_k+1(t) + D e_k(t) + Dw dd_k+1(t)``,

with ``eta = [delta xi; e_k(t-1)]`` and ``Xi = [[A, B], [C, D]]`` (29). The laws build it
with :func:`repetitive_process` from their closed-loop matrices; the analysis
(:mod:`ilc_control.analysis`) judges it.
"""

from dataclasses import dataclass

import control as ct
import numpy as np

from ..exceptions import DimensionError
from .causal import UncertainLoop
from .composite import Composite

__all__ = ["RepetitiveProcess", "repetitive_process", "trial_process", "loop_repetitive_process"]


@dataclass(frozen=True)
class RepetitiveProcess:
    """State-space data of a discrete linear repetitive process (28)/(63) at a frozen ``Delta = kappa I``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Bw: np.ndarray
    Dw: np.ndarray
    kappa: float = 0.0

    @property
    def Xi(self) -> np.ndarray:
        """The system matrix (29)/(65)."""
        return np.block([[self.A, self.B], [self.C, self.D]])

    @property
    def n_state(self) -> int:
        return self.A.shape[0]

    def trial_map(self, dt: float = 1) -> ct.StateSpace:
        """``G(z) = C (zI - A)^-1 B + D``, the trial-to-trial error map ``e_k -> e_k+1``, as a StateSpace."""
        return ct.ss(self.A, self.B, self.C, self.D, dt, name="trial-to-trial error map")

    def lifted(self, samples: int) -> np.ndarray:
        """``G_T``: the lower-triangular Toeplitz matrix of the Markov parameters of ``G(z)``.

        The trial-to-trial error map over one finite trial, ``e_k+1 = G_T e_k``, exact for a
        Delta repeated on every trial and no disturbance change.
        """
        if self.D.shape != (1, 1):
            raise DimensionError(f"lifted_map: implemented for one output, got {self.D.shape[0]}")
        T = samples
        h = np.empty(T)
        h[0] = self.D[0, 0]
        x = self.B[:, 0].copy()
        for i in range(1, T):
            h[i] = (self.C @ x)[0]
            x = self.A @ x
        idx = np.subtract.outer(np.arange(T), np.arange(T))
        return np.where(idx >= 0, h[np.clip(idx, 0, None)], 0.0)


def repetitive_process(c: Composite, Ah: np.ndarray, B1h: np.ndarray, B0h: np.ndarray,
                       kappa: float) -> RepetitiveProcess:
    """(28)/(63) from the closed loop ``A_hat`` and the input matrices of ``e_k(t-1)`` and ``e_k(t)``."""
    p = c.p
    Z = np.zeros
    Ct = c.Ct
    A = np.block([[Ah, B1h], [Z((p, 2 * c.n)), Z((p, p))]])
    B = np.vstack([B0h, np.eye(p)])
    Cr = np.hstack([-Ct @ Ah, -Ct @ B1h])
    D = np.eye(p) - Ct @ B0h
    Bw = np.vstack([c.Bdh, Z((p, c.nd))])
    Dw = -Ct @ c.Bdh                     # ERRATA A4: -C~ B^_d
    return RepetitiveProcess(A=A, B=B, C=Cr, D=D, Bw=Bw, Dw=Dw, kappa=float(kappa))


def trial_process(loop: UncertainLoop, K: np.ndarray,
                  K4: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The repetitive process (28) of a loop at plant time: ``Xi(Delta) = Xi0 + E Delta H``.

    The set-point (or feed-forward) change of trial k+1 is ``K e_k(t) + K4 e_k(t+1)``; the
    pass profile is the error shifted by one sample, as in the paper's (26)-(28). Returns
    ``(Xi0, E, H, n_state)`` with ``n_state`` the size of ``[delta xi; e_k(t-1)]``.
    """
    A, Bw, C, D0, F, G = loop.A, loop.Bw, loop.C, loop.D0, loop.F, loop.G
    N, p = A.shape[0], C.shape[0]
    Z = np.zeros
    Xi0 = np.block([[A, Bw @ K, Bw @ K4],
                    [Z((p, N)), Z((p, p)), np.eye(p)],
                    [-C @ A, -C @ Bw @ K, np.eye(p) - C @ Bw @ K4]])
    E = np.vstack([D0, Z((p, D0.shape[1])), -C @ D0])
    H = np.hstack([F, G @ K, G @ K4])
    return Xi0, E, H, N + p



def loop_repetitive_process(loop: UncertainLoop, K: np.ndarray, K4: np.ndarray, kappa: float) -> RepetitiveProcess:
    """(28) of any loop given at plant time (:func:`trial_process`) at a frozen ``Delta = kappa I``."""
    Xi0, E, H, ns = trial_process(loop, K, K4)
    Xi = Xi0 + E @ (float(kappa) * np.eye(E.shape[1])) @ H
    p, nd = loop.C.shape[0], loop.Bd.shape[1]
    return RepetitiveProcess(A=Xi[:ns, :ns], B=Xi[:ns, ns:], C=Xi[ns:, :ns], D=Xi[ns:, ns:],
                             Bw=np.vstack([loop.Bd, np.zeros((p, nd))]), Dw=-loop.C @ loop.Bd, kappa=float(kappa))
