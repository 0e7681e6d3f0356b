import control as ct
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control import signals


def test_reference_59():
    r = signals.paper_reference(200)
    assert r.shape == (201,)
    assert r[0] == 0 and np.all(r[1:101] == 200) and np.all(r[121:] == 300)
    np.testing.assert_array_equal(r[101:121], 200 + 5 * (np.arange(101, 121) - 100))


def test_prefilter_dc_gain_and_first_samples():
    assert ct.dcgain(signals.prefilter()) == pytest.approx(1.0, rel=1e-12)
    rd = signals.filtered_reference(200)
    # r_d(t) = (r_d(t-1) + r(t-1) + r(t-2)) / 3 from rest, with r(0) = 0, r(t >= 1) = 200:
    expected = [0.0, 0.0, 200 / 3, (200 / 3 + 400) / 3, ((200 / 3 + 400) / 3 + 400) / 3]
    np.testing.assert_allclose(rd[:5], expected, rtol=1e-14)
    assert rd[100] == pytest.approx(200, abs=1e-9) and rd[-1] == pytest.approx(300, abs=1e-9)


def test_prefilter_agrees_with_python_control():
    r = signals.paper_reference(200)
    t = np.arange(201)
    expected = ct.forced_response(signals.prefilter(), t, r).outputs
    np.testing.assert_allclose(signals.apply_prefilter(r), expected, atol=1e-10)


def test_disturbances():
    rep = signals.make_disturbance("repetitive", samples=201)
    d = rep.realise(trials=4)
    assert d.shape == (1, 1, 1, 201)
    np.testing.assert_allclose(d[0, 0, 0, :4], 10 * np.sin(np.arange(4)))
    non = signals.make_disturbance("nonrepetitive", samples=201)
    d = non.realise(trials=4, realisations=2, rng=3)
    assert d.shape == (2, 4, 1, 201)
    w = d - 10 * np.sin(np.arange(201))
    assert np.all(np.abs(w) <= 5) and w.std() > 2.5  # uniform on [-5, 5] has std 2.89
    assert not np.allclose(w[0, 0], w[0, 1])          # new every trial
    np.testing.assert_array_equal(d, non.realise(trials=4, realisations=2, rng=3))
    assert not signals.make_disturbance("none", samples=5).signal.any()
    with pytest.raises(ValueError, match="disturbance: expected one of"):
        signals.make_disturbance("gusty", samples=5)
    with pytest.raises(ilc.DimensionError):
        ilc.Disturbance(np.zeros((1, 2, 3)))
