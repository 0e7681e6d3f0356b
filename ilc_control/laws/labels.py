"""The signals' labels, one vocabulary for every loop, controller and trial response: python-control's
``name[i]`` on every channel (one channel too), ``y`` the measured output, ``d`` the disturbance, ``u`` the
command issued at ``t``, ``u(t-d)`` the command as it reaches a plant of delay ``d`` (the register's
states are named the same), ``y_r`` / ``u_ff`` the learnt set-point / feed-forward, ``r`` the reference.
"""

from __future__ import annotations

__all__ = ["applied_label", "learnt_label"]


def learnt_label(name: str, tau: int) -> str:
    """The label of a law's learnt signal as a loop reads it: ``name`` at plant time, ``name(t+tau)``
    where the command issued at ``t`` reads it ``tau`` samples ahead (the loop in the states that exist,
    the controller)."""
    return f"{name}(t+{tau})" if tau else name


def applied_label(d: int) -> str:
    """The label of the input as it reaches a plant of delay ``d``: ``u(t-d)``, the command issued ``d``
    samples earlier (``u`` itself without a delay), as the register's states are named."""
    return f"u(t-{d})" if d else "u"
