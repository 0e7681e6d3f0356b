"""A stand-in for a solver breakdown: an LMI builder whose first programs raise as CVXOPT's 'unknown' does."""

import ilc_control as ilc


def breaking(real, calls, times, record=lambda args: args[0]):
    """``real`` (an LMI builder) whose first ``times`` programs break down when solved; ``calls`` gets
    ``record(args)`` of every call (default: the first argument, the loops or ``Xi0``)."""
    def build(*args, **kwargs):
        calls.append(record(args))
        prog = real(*args, **kwargs)
        if len(calls) <= times:
            def broken(**solve_kwargs):
                raise ilc.NumericalFailureError("the solver ended 'unknown' (a stand-in)")
            prog.solve = broken
        return prog
    return build
