"""BatchProcess: the data every design and simulation starts from."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import control as ct
import numpy as np

from .._validation import Matrix, as_int, as_matrix, as_positive_float, as_signal, refuse_complex
from ..exceptions import DimensionError, ModelWarning
from .plant import add_input_delay, plant_from_tf, require_discrete
from .uncertainty import NormBoundedUncertainty

#: the layout of :meth:`BatchProcess.to_dict`
PROCESS_SCHEMA = "ilc-control/process/1"

__all__ = ["BatchProcess", "DELAY_VARIES"]

#: How a delay known only to a range may move: constant but unknown, from trial to trial, within a trial.
DELAY_VARIES = ("constant", "trial", "sample")


@dataclass(frozen=True, repr=False)
class BatchProcess:
    """A batch process with input delay: the data every design and simulation starts from.

    ``x(t+1) = (A + dA(t)) x(t) + (B + dB(t)) u(t - tau) + Bd d(t)``, ``y = C x``,
    run for trials of ``alpha + 1`` samples ``t = 0..alpha`` from rest.

    Parameters
    ----------
    plant : control.StateSpace or control.TransferFunction
        Nominal delay-free plant, discrete time, strictly proper (``D = 0``). A SISO transfer function
        P(z^-1) is realised as :func:`~ilc_control.plant_from_tf` does (observable canonical form).
    Bd : array_like, shape (n, nd), optional (keyword)
        Disturbance input matrix; default none (a zero column: no disturbance reaches the plant).
    tau : int
        Input delay in samples (``>= 0``).
    alpha : int
        Trial length: samples run ``t = 0..alpha``.
    reference : array_like, shape (alpha + 1,) or (p, alpha + 1)
        Reference trajectory ``r_d(t)`` (already prefiltered, if a prefilter is used).
    uncertainty : NormBoundedUncertainty or None
        The model uncertainty description (4), or None for a nominal process.
    disturbance_amplitude, disturbance_bound : float or None
        What the named disturbances mean for this process: ``"repetitive"`` is
        ``disturbance_amplitude * sin(t)`` through ``Bd``, ``"nonrepetitive"`` adds a draw uniform on
        ``[-disturbance_bound, disturbance_bound]`` on every trial (the paper's Section 5: 10 and 5).
        A process that declares none refuses the named disturbances in a simulation; pass the
        signal itself (an array, or a :class:`~ilc_control.signals.Disturbance`) instead.
    tau_range : (int, int) or None
        The delays the plant may really have, ``tau_min <= tau <= tau_max`` (a dead time identified
        to a range, or one that moves with the operating point). None (default): the delay is known,
        ``(tau, tau)``. ``tau`` stays the nominal delay. Certificates (:func:`~ilc_control.certify`,
        :func:`~ilc_control.delay_margin`) judge a law on every delay of the range.
    delay_varies : {"constant", "trial", "sample"}
        How the true delay may move in the range: constant but unknown (default), from trial to
        trial, or within a trial.

    Examples
    --------
    >>> import ilc_control as ilc, dataclasses
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> proc.A.shape, proc.tau, proc.alpha
    ((2, 2), 4, 200)
    >>> dataclasses.replace(proc, tau=10).tau
    10
    """

    plant: ct.StateSpace
    tau: int
    alpha: int
    reference: Matrix
    uncertainty: NormBoundedUncertainty | None = None
    name: str = field(default="", compare=False)
    disturbance_amplitude: float | None = None
    disturbance_bound: float | None = None
    tau_range: tuple[int, int] | None = None
    delay_varies: str = "constant"
    Bd: Matrix = field(default=None, kw_only=True)   # None: a zero column (see __post_init__)

    def __post_init__(self):
        if isinstance(self.plant, ct.TransferFunction):
            # as python-control users write it: P(z^-1) in its observable canonical realisation, the one
            # plant_from_tf builds (ERRATA C1); MIMO transfer functions have no canonical one here
            object.__setattr__(self, "plant", plant_from_tf(self.plant))
        require_discrete("plant", self.plant)
        if not isinstance(self.plant, ct.StateSpace):
            raise TypeError(f"plant: expected a control.StateSpace or a SISO control.TransferFunction, got"
                            f" {type(self.plant).__name__}")
        for label in ("A", "B", "C", "D"):
            refuse_complex(f"plant.{label}", getattr(self.plant, label))
        n, m, p = self.plant.nstates, self.plant.ninputs, self.plant.noutputs
        if np.any(self.plant.D != 0):
            raise ValueError("plant: expected a strictly proper plant (D = 0): y(t) = C x(t) in (3)")
        if p != m:
            raise DimensionError(
                f"plant: the set-point laws need as many inputs as outputs, got {m} inputs, {p} outputs")
        for label, M in (("A", self.plant.A), ("B", self.plant.B), ("C", self.plant.C)):
            if not np.all(np.isfinite(M)):
                raise ValueError(f"plant: expected finite matrices, got NaN or infinity in {label}")
        B, C = np.asarray(self.plant.B), np.asarray(self.plant.C)
        if not np.any(B):
            raise ValueError("plant: B = 0, the input does not act on the plant: nothing can be controlled")
        if not np.any(C):
            raise ValueError("plant: C = 0, nothing is measured")
        # no disturbance input given: one that is zero (the named disturbances then act on nothing)
        object.__setattr__(self, "Bd", np.zeros((n, 1)) if self.Bd is None else as_matrix("Bd", self.Bd, (n, None)))
        object.__setattr__(self, "tau", as_int("tau", self.tau, minimum=0))
        object.__setattr__(self, "alpha", as_int("alpha", self.alpha, minimum=2))
        if self.tau > self.alpha:
            raise ValueError(f"tau: the delay ({self.tau} samples) is longer than the trial (alpha = {self.alpha}):"
                             " no command issued in a trial reaches the plant within it")
        self._check_delay_range()
        ref = as_signal("reference", self.reference, self.alpha + 1, p)
        object.__setattr__(self, "reference", ref[0] if p == 1 else ref)
        CB = C @ B
        if np.linalg.matrix_rank(CB, tol=1e-12 * max(1.0, float(np.abs(C).max() * np.abs(B).max()))) < p:
            warnings.warn(f"plant: C B = {np.round(CB, 12).tolist()} is singular (relative degree above one): the"
                          " PD learning laws (23)/(60) update from e_k(t+1), which the input does not reach in one"
                          " sample, so along the trial rho(D) = 1 for some direction and they cannot converge there",
                          ModelWarning, stacklevel=3)
        if not np.any(ref):
            warnings.warn("reference: all zero; the relative thresholds (percent of the reference level) are"
                          " then undefined", ModelWarning, stacklevel=3)
        for label in ("disturbance_amplitude", "disturbance_bound"):
            value = getattr(self, label)
            if value is not None:
                object.__setattr__(self, label, as_positive_float(label, value, allow_zero=True))
        if self.disturbance_bound is not None and self.disturbance_amplitude is None:
            raise ValueError("disturbance_bound: given without disturbance_amplitude (the non-repetitive"
                             " disturbance is the repetitive one plus a bounded draw)")
        if self.uncertainty is not None:
            if not isinstance(self.uncertainty, NormBoundedUncertainty):
                raise TypeError(
                    "uncertainty: expected a NormBoundedUncertainty or None, got "
                    f"{type(self.uncertainty).__name__}")
            self.uncertainty.check_plant(n, m)

    def _check_delay_range(self) -> None:
        if self.delay_varies not in DELAY_VARIES:
            raise ValueError(f"delay_varies: expected one of {', '.join(map(repr, DELAY_VARIES))}, got"
                             f" {self.delay_varies!r}")
        if self.tau_range is None:
            return
        rng = self.tau_range
        if isinstance(rng, (str, bytes)) or not hasattr(rng, "__len__") or len(rng) != 2:
            raise TypeError(f"tau_range: expected a pair (tau_min, tau_max) of integers, got {rng!r}")
        lo, hi = as_int("tau_range[0]", rng[0], minimum=0), as_int("tau_range[1]", rng[1], minimum=0)
        if not lo <= self.tau <= hi:
            raise ValueError(f"tau_range: expected tau_min <= tau <= tau_max with the nominal tau = {self.tau},"
                             f" got {(lo, hi)}; widen the range to contain tau, or set tau inside it")
        if hi > self.alpha:
            raise ValueError(f"tau_range: tau_max = {hi} is longer than the trial (alpha = {self.alpha})")
        object.__setattr__(self, "tau_range", (lo, hi))

    @property
    def tau_interval(self) -> tuple[int, int]:
        """``(tau_min, tau_max)``: the delays the plant may have (``(tau, tau)`` when it is known)."""
        return (self.tau, self.tau) if self.tau_range is None else self.tau_range

    @property
    def delays(self) -> tuple[int, ...]:
        """Every delay of the range, in samples."""
        lo, hi = self.tau_interval
        return tuple(range(lo, hi + 1))

    # Shorthands used throughout the package and in notebooks.
    @property
    def A(self) -> np.ndarray:
        return self.plant.A

    @property
    def B(self) -> np.ndarray:
        return self.plant.B

    @property
    def C(self) -> np.ndarray:
        return self.plant.C

    def __repr__(self) -> str:
        # the dataclass repr prints every matrix and the whole reference: pages in a notebook
        unc = "nominal" if self.uncertainty is None else f"radius={self.uncertainty.radius:g}"
        n, m, p = self.n_states, self.n_inputs, self.n_outputs
        delay = f"tau={self.tau}"
        if self.tau_range is not None and self.tau_range != (self.tau, self.tau):
            delay += f" in {list(self.tau_range)} ({self.delay_varies})"
        return (f"BatchProcess({self.name or 'unnamed'!r}: {n} state{'s' * (n != 1)}, {m} input{'s' * (m != 1)},"
                f" {p} output{'s' * (p != 1)}, {delay}, alpha={self.alpha}, {unc})")

    @property
    def n_states(self) -> int:
        return self.plant.nstates

    @property
    def n_inputs(self) -> int:
        return self.plant.ninputs

    @property
    def n_outputs(self) -> int:
        return self.plant.noutputs

    @property
    def n_disturbances(self) -> int:
        return self.Bd.shape[1]

    @property
    def samples(self) -> int:
        """Samples per trial, ``alpha + 1`` (t = 0..alpha)."""
        return self.alpha + 1

    @property
    def reference_2d(self) -> np.ndarray:
        """The reference as a ``(p, alpha + 1)`` array."""
        return np.atleast_2d(self.reference)

    @property
    def reference_level(self) -> float:
        """Largest absolute reference value, the scale for relative RMS thresholds."""
        return float(np.max(np.abs(self.reference)))

    def augmented(self) -> BatchProcess:
        """The delayed plant as a process without delay: state ``[x; u(t-tau); ..; u(t-1)]``.

        Its uncertainty is ``D_a = [D; 0]``, ``Fa_a = [Fa, Fb, 0, ..]`` (dB acts on the register
        entry ``u(t - tau)``) and ``Fb_a = 0``: the same plant, the same uncertainty set. At
        ``tau = 0`` it is the process itself.
        """
        if self.tau == 0:
            return self
        m, tau = self.n_inputs, self.tau
        unc = None
        if self.uncertainty is not None:
            u = self.uncertainty
            q = u.D.shape[1]
            unc = NormBoundedUncertainty(np.vstack([u.D, np.zeros((tau * m, q))]),
                                         np.hstack([u.Fa, u.Fb, np.zeros((q, (tau - 1) * m))]),
                                         np.zeros((q, m)), radius=u.radius)
        with warnings.catch_warnings():
            # C_a B_a = 0 by construction (the input reaches y tau + 1 samples later): known, not news
            warnings.simplefilter("ignore", ModelWarning)
            return BatchProcess(plant=self.delayed_plant,
                                Bd=np.vstack([self.Bd, np.zeros((tau * m, self.Bd.shape[1]))]), tau=0,
                                alpha=self.alpha, reference=self.reference, uncertainty=unc,
                                name=f"{self.name} (delay augmented)", disturbance_amplitude=self.disturbance_amplitude,
                                disturbance_bound=self.disturbance_bound)

    def to_dict(self) -> dict:
        """The process as a JSON-ready dictionary (schema ``ilc-control/process/1``): the plant's matrices
        and sample time, ``Bd``, the delay and its range, the trial, the reference, the uncertainty and the
        named disturbances' levels; :meth:`from_dict` reads it back."""
        unc, dt = self.uncertainty, self.plant.dt
        return {"schema": PROCESS_SCHEMA, "name": self.name,
                "A": np.asarray(self.A).tolist(), "B": np.asarray(self.B).tolist(), "C": np.asarray(self.C).tolist(),
                "dt": None if dt is True else float(dt), "Bd": np.asarray(self.Bd).tolist(), "tau": self.tau,
                "alpha": self.alpha, "reference": np.asarray(self.reference).tolist(),
                "uncertainty": None if unc is None else {"D": np.asarray(unc.D).tolist(), "Fa": np.asarray(unc.Fa).tolist(),
                                                         "Fb": np.asarray(unc.Fb).tolist(), "radius": unc.radius},
                "disturbance_amplitude": self.disturbance_amplitude, "disturbance_bound": self.disturbance_bound,
                "tau_range": None if self.tau_range is None else list(self.tau_range),
                "delay_varies": self.delay_varies}

    @classmethod
    def from_dict(cls, data: Any) -> BatchProcess:
        """The process :meth:`to_dict` wrote (checked as a new ``BatchProcess`` is)."""
        if not isinstance(data, dict):
            raise TypeError(f"process: expected a dict (a process file's JSON object), got {type(data).__name__}")
        if data.get("schema") != PROCESS_SCHEMA:
            raise ValueError(f"process: expected schema {PROCESS_SCHEMA!r}, got {data.get('schema')!r}")
        missing = [k for k in ("A", "B", "C", "Bd", "tau", "alpha", "reference") if k not in data]
        if missing:
            raise ValueError(f"process: missing {', '.join(missing)}")
        try:
            A, B, C = (np.asarray(data[k], dtype=float) for k in ("A", "B", "C"))
            plant = ct.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])), True if data.get("dt") is None else data["dt"])
        except (ValueError, TypeError, IndexError) as exc:
            raise DimensionError(f"process: A, B, C do not make a state-space plant ({exc})") from exc
        unc = data.get("uncertainty")
        if unc is not None:
            if not isinstance(unc, dict) or not {"D", "Fa", "Fb"} <= set(unc):
                raise ValueError("process: uncertainty: expected null or {D, Fa, Fb, radius}")
            unc = NormBoundedUncertainty(D=unc["D"], Fa=unc["Fa"], Fb=unc["Fb"], radius=unc.get("radius", 1.0))
        rng = data.get("tau_range")
        return cls(plant=plant, Bd=data["Bd"], tau=data["tau"], alpha=data["alpha"], reference=data["reference"],
                   uncertainty=unc, name=str(data.get("name", "")),
                   disturbance_amplitude=data.get("disturbance_amplitude"),
                   disturbance_bound=data.get("disturbance_bound"), tau_range=None if rng is None else tuple(rng),
                   delay_varies=data.get("delay_varies", "constant"))

    @property
    def delayed_plant(self) -> ct.StateSpace:
        """The nominal plant with its input delay, as a ``control.StateSpace``."""
        return add_input_delay(self.plant, self.tau)

    @property
    def radius(self) -> float:
        """The uncertainty radius (0 for a nominal process)."""
        return 0.0 if self.uncertainty is None else self.uncertainty.radius
