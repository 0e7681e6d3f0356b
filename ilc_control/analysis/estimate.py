"""The input delay from data: one trial's input and output records, or the difference of two trials.

For each candidate delay ``d`` an ARX model of the process's order ``n``,
``y(t) = -sum_i A_i y(t - i) + sum_j B_j u(t - d - j) + e(t)`` (``i, j = 1..n``; for a plant of several
inputs and outputs every output on the past of every channel, one delay common to the inputs, as the
process's input delay is), is fitted by linear least squares over the whole trial; the plant is at rest when the trial starts, so the
records are continued by zeros before ``t = 0`` and every candidate is fitted on the same
equations with the same number of parameters (the structure selection of Ljung, *System
Identification: Theory for the User*, 2nd ed., 1999, with the delay as a structural parameter).
The interval holds every candidate that a likelihood-ratio test does not reject at level
``alpha``: ``N log(RSS_d / RSS_min) < chi2_1(1 - alpha)`` (a profile-likelihood interval, RSS the
residual sum of squares; with ``p`` outputs ``N log det`` of the residuals' covariance, and RSS the
``p``-th root of that determinant); the delay is the longest candidate in it (a shorter candidate nests
the longer one but for the tail of its regressors, so the least RSS alone is not decisive). A correlation estimate (the lag of the largest cross-correlation of the
input with the output's increments) is computed beside it, and where the two disagree the
interval is widened to hold both: the result is then less sure, never confidently wrong.

The difference of two trials of the same process cancels a disturbance that repeats from trial
to trial (both start at rest, so the difference is the plant's response to the input difference).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import as_int
from ..exceptions import DimensionError, InsufficientDataError

__all__ = ["DelayEstimate", "estimate_delay"]

#: chi-square quantiles with one degree of freedom for the levels offered
_CHI2_1 = {0.01: 6.6349, 0.05: 3.8415, 0.1: 2.7055}


@dataclass(frozen=True)
class DelayEstimate:
    """What :func:`estimate_delay` found.

    Attributes
    ----------
    delay : int
        The estimated input delay: the longest delay the likelihood-ratio test accepts.
    interval : (int, int)
        The delays consistent with the data at the level asked for (the likelihood-ratio test),
        widened to hold the correlation estimate where it disagrees.
    correlation_delay : int
        The cross-check: the lag of the largest input-output cross-correlation, less one (the
        plant's own sample of delay, ``y(t) = C x(t)``).
    rss : dict
        The residual sum of squares of every candidate (several outputs: the ``p``-th root of the
        determinant of the residuals' ``p x p`` sum of squares, so that ratios compare as for one).
    """

    delay: int
    interval: tuple[int, int]
    correlation_delay: int
    rss: dict[int, float] = field(default_factory=dict)

    def __repr__(self) -> str:
        return (f"DelayEstimate(delay={self.delay}, interval={list(self.interval)},"
                f" correlation says {self.correlation_delay})")


def _record(name: str, value: Any, T: int | None, channels: int | None = None) -> np.ndarray:
    """A record as ``(T, channels)``: a 1-D record is one channel, a 2-D one python-control's
    ``(channels, T)``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected a numeric record, got {type(value).__name__}") from exc
    if arr.ndim == 1 or (arr.ndim == 2 and arr.shape[1] == 1 and arr.shape[0] > 1 and channels in (None, 1)):
        arr = arr.reshape(1, -1)          # one channel, as a row or a column
    if arr.ndim != 2:
        raise DimensionError(f"{name}: expected a record of shape (T,) or (channels, T), got shape {np.shape(value)}")
    if channels is not None and arr.shape[0] != channels:
        raise DimensionError(f"{name}: expected {channels} channel(s) (the process's), got shape {arr.shape}"
                             " (records are (channels, T), as python-control's)")
    if T is not None and arr.shape[1] != T:
        raise DimensionError(f"{name}: expected {T} samples (the other record's), got {arr.shape[1]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values, got NaN or infinity")
    return arr.T


def _records(u: Any, y: Any, process: Any, baseline: Any) -> tuple[np.ndarray, np.ndarray]:
    """``u``, ``y`` as ``(T, channels)``, checked against each other and the process, less the baseline's."""
    m_in, p_out = (process.n_inputs, process.n_outputs) if process is not None else (None, None)
    u = _record("u", u, None, m_in)
    T = u.shape[0]
    y = _record("y", y, T, p_out)
    if baseline is not None:
        if not isinstance(baseline, (tuple, list)) or len(baseline) != 2:
            got = (f"a {type(baseline).__name__} of {len(baseline)}" if isinstance(baseline, (tuple, list))
                   else type(baseline).__name__)      # not the records themselves: hundreds of numbers
            raise TypeError(f"baseline: expected a pair (u0, y0) of another trial's records, got {got}")
        u = u - _record("baseline[0]", baseline[0], T, u.shape[1])
        y = y - _record("baseline[1]", baseline[1], T, y.shape[1])
    return u, y


def _shifted(x: np.ndarray, k: int) -> np.ndarray:
    """``x(t - k)`` with zeros before the record (the plant at rest), along the first axis."""
    out = np.zeros_like(x)
    if k < x.shape[0]:
        out[k:] = x[:x.shape[0] - k]
    return out


def estimate_delay(u: Any, y: Any, process: Any = None, *, baseline: tuple[Any, Any] | None = None,
                   candidates: Any = None, order: int | None = None, level: float = 0.05,
                   cross_check: bool = True) -> DelayEstimate:
    """The input delay of a plant from one trial's records (plant at rest at the start).

    Parameters
    ----------
    u, y : array_like, shape (T,) or (channels, T)
        The input as it was issued to the plant (the commands) and the measured output (several
        channels as python-control's signals are: one row per channel; with a process, its numbers of
        inputs and outputs).
    process : BatchProcess, optional
        Gives the ARX order (``process.n_states``).
    baseline : (u0, y0), optional
        Another trial of the same process: the difference ``(u - u0, y - y0)`` is used, which cancels
        a repetitive disturbance.
    candidates : sequence of int, optional
        The delays to compare (default every delay up to a quarter of the trial).
    order : int, optional
        The ARX order, lags per channel (default the process's states over its outputs, rounded up:
        the order for one output; else 2).
    level : {0.05, 0.01, 0.1}
        The test level of the interval.
    cross_check : bool
        Widen the interval to hold the correlation estimate where it disagrees (default). False for
        records taken in closed loop: the feedback correlates the input with the output at every lag,
        so the correlation does not point at the delay, while the least-squares fit of the ARX model
        still identifies it (the direct method of closed-loop identification, Ljung 1999, Section 13.4).

    Raises
    ------
    InsufficientDataError
        The input does not excite the plant enough to tell the candidates apart (too short, zero,
        or the regression is rank deficient).

    Examples
    --------
    >>> import numpy as np, control as ct, ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> u = np.random.default_rng(0).standard_normal(201)
    >>> y = ct.forced_response(ilc.add_input_delay(proc.plant, 7), U=u).outputs
    >>> ilc.estimate_delay(u, y, proc).delay
    7
    """
    if not isinstance(cross_check, bool):
        raise TypeError(f"cross_check: expected True or False, got {cross_check!r}")
    u, y = _records(u, y, process, baseline)
    T = u.shape[0]
    if level not in _CHI2_1:
        raise ValueError(f"level: expected one of {sorted(_CHI2_1)}, got {level!r}")
    m, p = u.shape[1], y.shape[1]
    # the lags: a plant of n states and p outputs has (generically) a left matrix-fraction model of
    # ceil(n / p) lags; more make the noise-free regression rank deficient
    n = (as_int("order", order, minimum=1) if order is not None else
         -(-process.n_states // p) if process is not None else 2)
    if candidates is None:          # every delay up to a quarter of the trial: cheap, and wide of any range
        candidates = range(0, T // 4 + 1)
    cands = sorted({as_int("candidates", c, minimum=0) for c in candidates})
    if not cands:
        raise ValueError("candidates: expected at least one delay")
    if T < (m + p) * n + cands[-1] + 10:
        raise InsufficientDataError(f"u, y: {T} samples are too few for an order-{n} model and delays up to"
                                    f" {cands[-1]}; record a longer trial")
    scale = float(np.max(np.abs(u)))
    if scale == 0 or np.count_nonzero(u) < 2 * n:
        raise InsufficientDataError("u: the input is zero (or nearly so) over the trial: it does not excite the"
                                    " plant (trial 0 of a set-point law issues no command); record a trial with"
                                    " a step or random input")
    Yr = np.column_stack([_shifted(y, i) for i in range(1, n + 1)])
    rss: dict[int, float] = {}
    for d in cands:
        X = np.column_stack([Yr] + [_shifted(u, d + j) for j in range(1, n + 1)])
        sv = np.linalg.svd(X, compute_uv=False)
        if sv[-1] <= 1e-10 * sv[0]:
            raise InsufficientDataError(f"u, y: the regression for delay {d} is rank deficient (the input does"
                                        f" not excite an order-{n} model of every input); record a richer input")
        theta, *_ = np.linalg.lstsq(X, y, rcond=None)
        r = y - X @ theta
        # one output: its RSS; several: the p-th root of det(R'R), whose log ratio is the likelihood's
        sign, logdet = np.linalg.slogdet(r.T @ r)
        rss[d] = float(np.exp(logdet / p)) if sign > 0 else 0.0
    least = min(rss, key=lambda d: rss[d])
    floor = max(rss[least], 1e-300 * T)
    ok = [d for d in cands if T * p * np.log(max(rss[d], floor) / floor) < _CHI2_1[level]]
    # a candidate one sample short holds the true regressors but the last (the tail of the impulse
    # response, small): it fits almost as well and sometimes better. The longest delay the data
    # accept is the one whose leading coefficient the data need (measured on the case study: with the
    # least-RSS candidate 11 of 260 trials with 1 % noise were one sample short, with this rule none)
    best = max(ok)
    un = u / np.maximum(np.linalg.norm(u, axis=0), 1e-300)          # every channel on one scale
    dy = np.diff(y, axis=0, prepend=0.0)
    dy = dy / np.maximum(np.linalg.norm(dy, axis=0), 1e-300)
    xc = [float(np.sum(np.abs(_shifted(un, d + 1).T @ dy))) for d in cands]
    corr = cands[int(np.argmax(xc))]
    lo, hi = (min(ok + [corr]), max(ok + [corr])) if cross_check else (min(ok), max(ok))
    return DelayEstimate(delay=best, interval=(lo, hi), correlation_delay=corr, rss=rss)
