"""A stand-in for a solver breakdown: an LMI builder whose first programs raise as CVXOPT's 'unknown' does."""

import ilc_control as ilc


def breaking(real, calls, times, record=lambda args: args[0], when=None):
    """``real`` (an LMI builder) whose first ``times`` programs break down when solved (or, given ``when``,
    every program whose arguments ``when(args)`` holds for); ``calls`` gets ``record(args)`` of every call
    (default: the first argument, the loops or ``Xi0``)."""
    def build(*args, **kwargs):
        calls.append(record(args))
        prog = real(*args, **kwargs)
        if (len(calls) <= times) if when is None else when(args):
            def broken(**solve_kwargs):
                raise ilc.NumericalFailureError("the solver ended 'unknown' (a stand-in)")
            prog.solve = broken
        return prog
    return build
