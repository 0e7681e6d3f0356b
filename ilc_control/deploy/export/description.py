"""The learning law within a cycle, written once: what the machine's controller runs at each sample.

These functions are the one description both exports are generated from (:mod:`.codegen` turns
them into C99 and into IEC 61131-3 Structured Text), and they run as they are in Python, on numpy
arrays, which is how the tests hold the description to :class:`~ilc_control.Runtime` (the same
operations in the same order: :meth:`Runtime._advance_time` and :meth:`Runtime._command`).

The subset of Python used is what both languages have: functions of a state ``s`` and typed scalars,
``for`` over ``range``, ``if``/``else``, assignments to scalars and array elements, and the
intrinsic ``isfinite``. Upper-case names are the law's constants (matrices and sizes), fixed when the
code is generated; an ``if`` on constants alone is decided then (only the branch taken is emitted).
The state ``s`` holds, for one cycle: ``XH`` the observer's estimate, ``XP`` the predicted state,
``H`` the commands issued (``TAU`` zero rows in front, as the predictor's window reads before 0),
``FF`` the part of each command known before the cycle (the learnt profile through ``K1``, or the
direct law's feed-forward), ``XPT`` (direct law) the predicted state per sample for the learning.

Status codes: 0 done; 1 the command was not finite or overflowed (not issued, the cycle aborted);
2 the measurement was not finite (nothing changed); 3 no cycle running or past its last sample.
"""

# The description is Python only in form: it is read by codegen, and run by the tests with the law's
# constants injected as globals. Hence the names below that are not defined in this module.
# flake8: noqa
# mypy: ignore-errors
# ("State" and the array annotations "in[size]" / "out[size]" are read by codegen, not by a type checker:
# the state is a C struct or the function block's variables, an array a pointer or a VAR_IN_OUT.)


def init(s: "State") -> int:
    s.RUN = 0
    s.TT = 0
    s.FB = 0
    return 0


def command(s: "State", t: int) -> int:
    jc: int = t + LEAD
    acc: float = 0.0
    size: float = 0.0
    if TAU == 0:
        for i in range(N):
            s.XP[i] = s.XH[i]
    elif jc % TAU == 0:
        # the predicted state from its definition: A^tau xh + sum_j Phi_j u(jc - tau + j)
        for i in range(N):
            acc = 0.0
            for k in range(N):
                acc = acc + ATAU[i, k] * s.XH[k]
            for k in range(TAU * M):
                acc = acc + PHI[i, k] * s.H[jc * M + k]
            s.XP[i] = acc
    if DIRECT:
        for i in range(N):
            s.XPT[jc * N + i] = s.XP[i]
    for i in range(M):
        acc = s.FF[jc * M + i]
        if DIRECT:
            if s.FB != 0:
                for k in range(N):
                    acc = acc + KD1[i, k] * s.XP[k]
        elif MEASURED:
            for k in range(P):
                acc = acc - K1[i, k] * s.YM[k]
            for k in range(N):
                acc = acc + K2[i, k] * s.XP[k]
        else:
            for k in range(N):
                acc = acc + G[i, k] * s.XP[k]
        s.U[i] = acc
        size = size + acc * acc
    # before the limits, which would make an infinite command finite; NaN fails the comparison
    if not size < 1e300:
        s.RUN = 0
        return 1
    for i in range(M):
        if HAS_UMIN:
            if s.U[i] < UMIN[i]:
                s.U[i] = UMIN[i]
        if HAS_UMAX:
            if s.U[i] > UMAX[i]:
                s.U[i] = UMAX[i]
        s.H[(TAU + jc) * M + i] = s.U[i]
    return 0


def advance(s: "State", t: int) -> int:
    jc: int = t + LEAD
    j: int = 0
    status: int = 0
    acc: float = 0.0
    if jc < T:
        status = command(s, t)
        if status != 0:
            return status
    if t >= START:
        j = t - TAU + LEAD
        for i in range(M):
            if j < T:
                s.V[i] = s.H[(TAU + j) * M + i]
            else:
                s.V[i] = 0.0
        for i in range(P):
            acc = s.YM[i]
            for k in range(N):
                acc = acc - C[i, k] * s.XH[k]
            s.INNOV[i] = acc
    if TAU > 0:
        if jc + 1 < T:
            for i in range(M):
                s.UU[i] = s.H[(TAU + jc) * M + i]
    if t >= START:
        for i in range(N):
            acc = 0.0
            for k in range(N):
                acc = acc + A[i, k] * s.XH[k]
            for k in range(M):
                acc = acc + B[i, k] * s.V[k]
            for k in range(P):
                acc = acc + L[i, k] * s.INNOV[k]
            s.TMP[i] = acc
        for i in range(N):
            s.XH[i] = s.TMP[i]
    if TAU > 0:
        if jc + 1 < T:
            for i in range(N):
                acc = 0.0
                for k in range(N):
                    acc = acc + A[i, k] * s.XP[k]
                for k in range(M):
                    acc = acc + B[i, k] * s.UU[k]
                for k in range(P):
                    acc = acc + ATL[i, k] * s.INNOV[k]
                s.TMP[i] = acc
            for i in range(N):
                s.XP[i] = s.TMP[i]      # after the whole product: it reads the old XP
            if t < 0:
                for i in range(P):
                    s.INNOV[i] = 0.0
    return 0


def begin_cycle(s: "State", profile: "in[T * PW]", feedback: int, early: "out[LEAD * M + 1]") -> int:
    status: int = 0
    for i in range(N):
        s.XH[i] = 0.0
        s.XP[i] = 0.0
        s.TMP[i] = 0.0
    for i in range((T + TAU) * M):
        s.H[i] = 0.0
    for i in range(M):
        s.V[i] = 0.0
        s.UU[i] = 0.0
        s.U[i] = 0.0
    for i in range(P):
        s.YM[i] = 0.0
        s.INNOV[i] = 0.0
    for jc in range(T):
        for i in range(M):
            if DIRECT:
                s.FF[jc * M + i] = profile[jc * M + i]
            else:
                acc: float = 0.0
                for k in range(P):
                    acc = acc + K1[i, k] * profile[jc * P + k]
                s.FF[jc * M + i] = acc
    s.FB = feedback
    s.RUN = 1
    for t in range(-LEAD, 0):
        s.TT = t
        status = advance(s, t)
        if status != 0:
            return status
    s.TT = 0
    for jc in range(LEAD):
        for i in range(M):
            early[jc * M + i] = s.H[(TAU + jc) * M + i]
    return 0


def step(s: "State", y: "in[P]", u: "out[M]") -> int:
    t: int = s.TT
    status: int = 0
    if s.RUN == 0:
        return 3
    if t >= T:
        return 3
    for i in range(P):
        if not isfinite(y[i]):
            return 2
    for i in range(P):
        s.YM[i] = y[i]
    status = advance(s, t)
    if status != 0:
        for i in range(M):
            u[i] = 0.0
        return status
    for i in range(M):
        if t + LEAD < T:
            u[i] = s.H[(TAU + t + LEAD) * M + i]
        else:
            u[i] = 0.0
    s.TT = t + 1
    return 0
