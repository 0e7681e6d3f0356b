"""Why no certificate along the trial covers a delay that moves within it (``delay_varies="sample"``).

``python benchmarks/delay_sample_channel.py`` (about 25 s). It prints the numbers the guide cites for the
range law over 3..6 at tau 4 (``design_over_delays`` from the paper's Case 1 gains).

The moving delay is written as a channel of the loop at one delay ``c`` of the range. The plant reads
``u(t - c) + p(t)``, and ``q(t)`` holds the register's differences ``u(t - d) - u(t - c)``, ``d != c``, so
``p(t)`` is one component of ``q(t)``, or 0. The script checks that this lifted linear fractional
transformation equals ``setpoint_map`` of a per-sample sequence. It then runs the lifted small-gain test of
``analysis/delay_robust.py`` with ``|p(s)| <= |q(s)|`` (one multiplier, a grid in ``log lambda``). It also
measures what the sequences themselves do: the worst periodic sequence of period up to 4, repeated on
every trial, and the growth of products of random sequences' maps.

A tighter description is tried last, the certificate ``certify`` now uses
(``ilc.analysis.moving_delay_test``): the channel at the shortest delay, its inputs the register's
consecutive differences ``w_i(t) = u(t - i - 1) - u(t - i)``, each with a gain ``s_i(t) = [d(t) > i]`` in the
sector ``[0, 1]`` (one multiplier a difference, searched). This leaves out the negative selections the ball
holds. It is run on the range law and on the same law with its learning gain scaled down and its filter
slower.
"""

import dataclasses
import itertools

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

import ilc_control as ilc
from ilc_control.analysis.delay import filter_matrix, learning_map, setpoint_map, update_matrix
from ilc_control.analysis.delay_robust import _largest, _test_parts
from ilc_control.laws.causal import uncertainty_of
from ilc_control.laws.phases import phase_loops


def channel(proc, law, c):
    """``(M0, U, V, H, lift)``: the learnt profile's map at delay ``c`` and the switching channel lifted over
    the trial (``p`` in, ``q`` out), and ``lift(seq)`` the map of a per-sample sequence closed through it."""
    delays, T, p = proc.delays, proc.samples, proc.n_outputs
    R = max(delays[-1], law.tau)
    ph = {d: phase_loops(proc, law, d, register=R) for d in delays}
    tau_c, others = ph[c][3], [d for d in delays if d != c]
    _, _, Fb = uncertainty_of(proc)
    n, m = proc.B.shape
    loop = ph[c][0]
    Bp = np.zeros((loop.A.shape[0], m))
    Bp[:n] = proc.B                             # the plant's input column: where the delays' loops differ
    nv, md, S = loop.Bw.shape[1], m * len(others), T + tau_c
    cols = T * nv + S * m
    Z, Y, Qs = np.zeros((loop.A.shape[0], cols)), np.zeros((T * p, cols)), np.zeros((S * md, cols))
    for i, s in enumerate(range(-tau_c, T)):
        k = 1 if s < 0 else 2 if s >= T - tau_c else 0
        Lc = ph[c][k]
        W = np.zeros((nv, cols))
        if s + tau_c < T:
            W[:, (s + tau_c) * nv:(s + tau_c + 1) * nv] = np.eye(nv)
        Ps = np.zeros((m, cols))
        Ps[:, T * nv + i * m:T * nv + (i + 1) * m] = np.eye(m)
        if s >= 0:
            Y[s * p:(s + 1) * p] = loop.C @ Z
        Qs[i * md:(i + 1) * md] = np.vstack([(ph[d][k].Cv - Lc.Cv) @ Z + (ph[d][k].Dv - Lc.Dv) @ W for d in others])
        Z = Lc.A @ Z + Lc.Bw @ W + Bp @ Ps
    G0, Hyp, V, H = Y[:, :T * nv], Y[:, T * nv:], Qs[:, :T * nv], Qs[:, T * nv:]
    Lam, Q = update_matrix(law, T, p), filter_matrix(law, T, p)
    M0, U = Q - Q @ Lam @ G0, -Q @ Lam @ Hyp

    def select(seq):
        Sel = np.zeros((S * m, S * md))
        for i, s in enumerate(range(-tau_c, T)):
            d = seq[max(s, 0)]
            if d != c:
                b = others.index(d)
                Sel[i * m:(i + 1) * m, i * md + b * m:i * md + (b + 1) * m] = np.eye(m)
        return Sel

    def lift(seq):
        Sel = select(seq)
        return G0 + Hyp @ np.linalg.solve(np.eye(S * m) - Sel @ H, Sel @ V)

    def profile_map(seq):
        Sel = select(seq)
        return M0 + U @ np.linalg.solve(np.eye(S * m) - Sel @ H, Sel @ V)

    return M0, U, V, H, lift, profile_map


def small_gain(M0, U, V, H, P):
    """The smallest largest eigenvalue of the test matrix over a grid of ``log lambda`` (below 0 certifies):
    the lifted small-gain test's own matrix, with the channel's bound ``|p| <= |q|`` (radius 1)."""
    N0, N1 = _test_parts(M0, U, V, H, P, 1.0)
    return float(min(_largest(N0 + np.exp(t) * N1) for t in np.linspace(-20, 20, 81)))


def _rho(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def main():
    proc = dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6))
    law = ilc.design_over_delays(proc, ilc.cases.paper_gains(1, "indirect")).law
    c = law.tau
    M0, U, V, H, lift, profile_map = channel(proc, law, c)
    rng = np.random.default_rng(1)
    seq = rng.choice(np.asarray(proc.delays), size=proc.samples)
    G = setpoint_map(proc, law, seq)
    print(f"range law: designed for delay {c}, filter pole {law.filter_pole}, lead {law.error_lead}")
    print(f"the channel's map of a random sequence against setpoint_map: {np.abs(lift(seq) - G).max():.1e}"
          f" (entries up to {np.abs(G).max():.2f})")
    print(f"the channel's gain over a trial, ||H||_2 = {np.linalg.norm(H, 2):.3f}")
    P = solve_discrete_lyapunov(M0.T, np.eye(M0.shape[0]))
    one, lyap = small_gain(M0, U, V, H, np.eye(M0.shape[0])), small_gain(M0, U, V, H, P / np.linalg.eigvalsh(P).max())
    print(f"small-gain test, largest eigenvalue (certified below 0): P = I {one:.1f}, P = the nominal map's"
          f" Lyapunov matrix {lyap:.1f}")
    worst = max(((_rho(profile_map(np.array([w[t % n] for t in range(proc.samples)]))), w)
                 for n in (1, 2, 3, 4) for w in itertools.product(proc.delays, repeat=n)), key=lambda x: x[0])
    print(f"periodic sequences of period <= 4, repeated on every trial: the largest spectral radius {worst[0]:.3f}"
          f" at {list(worst[1])}")
    maps = [profile_map(rng.choice(np.asarray(proc.delays), size=proc.samples)) for _ in range(40)]
    print(f"40 random sequences: the largest norm of one trial's map {max(np.linalg.norm(M, 2) for M in maps):.2f}")
    for run in range(3):
        X, logs = np.eye(M0.shape[0]), []
        for k in range(200):
            X = maps[rng.integers(40)] @ X
            nrm = np.linalg.norm(X, 2)
            logs.append(np.log(nrm))
            X /= nrm
        print(f"  a product of 200 of them drawn at random ({run + 1}): mean growth a trial"
              f" {np.exp(np.mean(logs[50:])):.2f} (after the first 50)")
    print("the sector test on the consecutive differences at the shortest delay (ilc.analysis.moving_delay_test;"
          " certified below 0, inf: no multiplier makes its part on the differences negative definite):")
    seqs = [rng.choice(np.asarray(proc.delays), size=proc.samples) for _ in range(20)]
    for gain, pole in ((1.0, law.filter_pole), (0.2, 0.9), (0.05, 0.9)):
        weak = dataclasses.replace(law, K3=gain * np.asarray(law.K3), filter_pole=pole)
        norm = max(np.linalg.norm(learning_map(proc, weak, s), 2) for s in seqs)
        test = ilc.analysis.moving_delay_test(proc, weak)
        bound = "" if test.bound is None else f", ||M||_2 <= {test.bound:.4f} for every sequence"
        print(f"  learning gain x {gain}, filter pole {pole}: largest eigenvalue {test.largest:.4f}{bound};"
              f" 20 random sequences' largest norm {norm:.3f}")


if __name__ == "__main__":
    main()
