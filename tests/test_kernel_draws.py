"""kappa(t) and the disturbance drawn inside the block kernels (ilc_control.sim.pcg).

The expected numbers come from numpy: its PCG64 ``advance`` and ``random_raw``, ``Generator.random``
and ``uniform``, and the runs whose draws numpy makes (the path taken for any other generator).
"""

import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.model import make_disturbance
from ilc_control.sim import draws, pcg

PROC = ilc.cases.injection_molding(tau=4)


@pytest.mark.parametrize("delta", [0, 1, 2, 201, 6030 * 77, 2**40 + 12345, 2**64 + 3])
def test_the_jump_is_numpy_advance(delta):
    bg = np.random.PCG64(2024)
    st = bg.state["state"]
    A, C = pcg.jump(pcg.MULTIPLIER, st["inc"], delta)
    bg.advance(delta)
    assert (A * st["state"] + C) % 2**128 == bg.state["state"]["state"]


@pytest.mark.parametrize("seed", [0, 7, 2**63 + 11])
def test_a_block_draws_what_numpy_draws(seed):
    # a block of 5 realisations starting at realisation 3 of 9, fresh kappa over 3 trials and a
    # disturbance of 2 channels: against numpy drawing all of kappa, then all of the disturbance
    M, depth, T, nd, i0, Mb = 9, 3, 7, 2, 3, 5
    r, b = 0.5, 5.0
    rng = np.random.default_rng(seed)
    st = rng.bit_generator.state["state"]
    kappa = rng.uniform(-r, r, size=(M, depth, T))
    base = np.arange(nd * T, dtype=float).reshape(nd, T) / 7
    dist = rng.uniform(-b, b, size=(M, depth, nd, T)) + base
    gen, genf = pcg.spec(st["state"], st["inc"], kappa_mode=pcg.KAPPA_DRAWN_PER_TRIAL, kappa_offset=i0 * depth * T,
                         kappa_stride=depth * T, dist_drawn=True, dist_offset=M * depth * T + i0 * depth * nd * T,
                         dist_stride=depth * nd * T, kappa_scale=(r - (-r), -r), dist_scale=(b - (-b), -b))
    state = np.zeros((4, Mb), dtype=np.uint64)
    pcg._start_states(gen, state)
    kept = np.zeros((M, depth, T))
    for k in range(depth):
        kap, dd = np.zeros((T, Mb)), np.zeros((T, nd, Mb))
        pcg._draw_kappa(gen, genf, state, k, kap, kept, i0)
        pcg._draw_disturbance(gen, genf, state, base[None, None], dd)
        np.testing.assert_array_equal(kap.T, kappa[i0:i0 + Mb, k])
        np.testing.assert_array_equal(np.transpose(dd, (2, 1, 0)), dist[i0:i0 + Mb, k])
    np.testing.assert_array_equal(kept[i0:i0 + Mb], kappa[i0:i0 + Mb])


def test_the_raw_stream_is_numpy_pcg64():
    # the 64-bit outputs behind the doubles: 2**53 * u is the output's top 53 bits
    bg = np.random.PCG64(99)
    st = bg.state["state"]
    raw = bg.random_raw(50)
    gen, genf = pcg.spec(st["state"], st["inc"], kappa_mode=pcg.KAPPA_DRAWN_ONCE, kappa_offset=0, kappa_stride=50,
                         dist_drawn=False, dist_offset=0, dist_stride=0, kappa_scale=(1.0, 0.0),
                         dist_scale=(0.0, 0.0))
    state, kap = np.zeros((4, 1), dtype=np.uint64), np.zeros((50, 1))
    pcg._start_states(gen, state)
    pcg._draw_kappa(gen, genf, state, 0, kap, np.empty((0, 1, 1)), 0)
    np.testing.assert_array_equal((kap[:, 0] * 2.0**53).astype(np.uint64), raw >> np.uint64(11))


def _numpy_draws(monkeypatch):
    original = draws.Draws.__init__

    def init(self, *args, **kwargs):
        kwargs["in_kernel"] = False
        original(self, *args, **kwargs)
    monkeypatch.setattr(draws.Draws, "__init__", init)


@pytest.mark.parametrize("law", ["indirect", "direct"])
@pytest.mark.parametrize("uncertainty", ["repeated", "fresh", "none", "fixed"])
@pytest.mark.parametrize("disturbance", ["repetitive", "nonrepetitive"])
@pytest.mark.parametrize("M, keep", [(8, "all"), (300, "rms"), (260, "last")])
def test_kernel_draws_are_numpy_draws_bitwise(monkeypatch, law, uncertainty, disturbance, M, keep):
    loop = (ilc.ILCLoop if law == "indirect" else ilc.DirectILCLoop)(PROC, ilc.cases.paper_gains(3, law))
    kw = dict(uncertainty=uncertainty, disturbance=disturbance, realisations=M, keep=keep,
              kappa=0.2 if uncertainty == "fixed" else None)
    g_kernel, g_numpy = np.random.default_rng(31), np.random.default_rng(31)
    a = loop.run(6, seed=g_kernel, **kw)
    _numpy_draws(monkeypatch)
    b = loop.run(6, seed=g_numpy, **kw)
    np.testing.assert_array_equal(a.rms, b.rms)
    if keep != "rms":
        np.testing.assert_array_equal(a.outputs, b.outputs)
    if b.kappa is None:
        assert a.kappa is None
    else:
        np.testing.assert_array_equal(a.kappa, b.kappa)
    assert g_kernel.bit_generator.state == g_numpy.bit_generator.state


def test_only_numpy_default_generator_is_drawn_in_the_kernel():
    # PCG64DXSM is another stream: numpy draws it, and the numbers are its own
    loop = ilc.ILCLoop(PROC, ilc.cases.paper_gains(3, "indirect"))
    g = np.random.Generator(np.random.PCG64DXSM(4))
    res = loop.run(3, realisations=10, seed=g, uncertainty="fresh", keep="all")
    ref = np.random.Generator(np.random.PCG64DXSM(4)).uniform(-0.5, 0.5, size=(10, 3, PROC.samples))
    np.testing.assert_array_equal(res.kappa, ref)
    d = draws.Draws(PROC, make_disturbance("none", samples=PROC.samples), mode="fresh", kappa=None, M=10,
                    trials=3, rng=np.random.Generator(np.random.PCG64DXSM(4)), block=256, keep_kappa=True,
                    in_kernel=True)
    assert not d.in_kernel


@pytest.mark.parametrize("M", [300, 8])
def test_a_buffered_32_bit_half_survives_as_a_whole_draw_leaves_it(M):
    # a 32-bit integer draw leaves half of a 64-bit output buffered; doubles do not touch it, so
    # after a run the next 32-bit draws are those after one whole-array draw (numpy's advance
    # alone would drop it)
    loop = ilc.ILCLoop(PROC, ilc.cases.paper_gains(3, "indirect"))
    g = np.random.default_rng(12)
    g.integers(0, 2**31, dtype=np.uint32)
    ref = np.random.default_rng(12)
    ref.integers(0, 2**31, dtype=np.uint32)
    loop.run(4, realisations=M, seed=g, uncertainty="fresh", disturbance="nonrepetitive", keep="rms")
    ref.random(M * 4 * PROC.samples * 2)
    assert g.bit_generator.state == ref.bit_generator.state
    assert g.integers(0, 2**31, size=3, dtype=np.uint32).tolist() == ref.integers(0, 2**31, size=3,
                                                                                     dtype=np.uint32).tolist()
