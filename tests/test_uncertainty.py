import numpy as np
import pytest

import ilc_control as ilc


@pytest.fixture
def unc():
    return ilc.cases.injection_molding().uncertainty


def test_case_study_uncertainty_of_section_5(unc):
    assert unc.radius == 0.5
    dA, dB = unc.perturbation(0.5)
    # D = I, Delta = 0.5 I: dA = 0.5 Fa, dB = 0.5 Fb
    np.testing.assert_allclose(dA, [[0.04, 0.0], [0.04, 0.0]])
    np.testing.assert_allclose(dB, [[0.05], [0.07]])
    np.testing.assert_array_equal(unc.vertices(), [-0.5, 0.5])
    np.testing.assert_allclose(unc.grid(5), [-0.5, -0.25, 0, 0.25, 0.5])


def test_radius_is_the_same_as_scaling_D(unc):
    scaled = ilc.NormBoundedUncertainty(0.5 * unc.D, unc.Fa, unc.Fb, radius=1.0)
    for k in (-0.3, 0.2, 0.5):
        np.testing.assert_allclose(unc.perturbation(k)[0], scaled.perturbation(2 * k)[0])
    with pytest.raises(ValueError, match="exceeds the radius"):
        unc.perturbation(0.6)
    full = np.array([[0.3, 0.1], [-0.2, 0.2]])
    np.testing.assert_allclose(unc.perturbation(full)[1], unc.D @ full @ unc.Fb)


@pytest.mark.parametrize("mode, depth", [("none", 1), ("fixed", 1), ("repeated", 1), ("fresh", 7)])
def test_realisation_modes(unc, mode, depth):
    kw = {"kappa": -0.25} if mode == "fixed" else {}
    k = unc.realise(mode, trials=7, samples=201, realisations=3, rng=1, **kw)
    assert k.shape == (3, depth, 201)
    assert np.all(np.abs(k) <= 0.5)
    if mode == "none":
        assert not k.any()
    if mode == "fixed":
        assert np.all(k == -0.25)
    if mode in ("repeated", "fresh"):
        assert k.std() > 0.2   # uniform on [-0.5, 0.5] has std 0.289
        np.testing.assert_array_equal(k, unc.realise(mode, trials=7, samples=201, realisations=3, rng=1))


@pytest.mark.parametrize("radius", [0.5, 0.123, 1.7])
def test_random_kappa_is_numpys_uniform_bitwise(unc, radius):
    # kappa is drawn as a bare fill scaled in place, for speed: the same doubles as rng.uniform
    import dataclasses
    u = dataclasses.replace(unc, radius=radius)
    k = u.realise("fresh", trials=7, samples=201, realisations=30, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(k, np.random.default_rng(5).uniform(-radius, radius, (30, 7, 201)))


@pytest.mark.parametrize("kwargs, exc, words", [
    (dict(mode="sometimes"), ValueError, "uncertainty: expected one of"),
    (dict(mode="fixed"), ValueError, "needs a kappa"),
    (dict(mode="fixed", kappa=0.7), ValueError, r"\[-0.5, 0.5\]"),
    (dict(mode="repeated", kappa=0.1), ValueError, "only used with"),
])
def test_realise_rejects_bad_input(unc, kwargs, exc, words):
    with pytest.raises(exc, match=words):
        unc.realise(trials=3, samples=10, **kwargs)


def test_shapes_are_checked():
    with pytest.raises(ilc.DimensionError, match=r"Fa: expected shape \(2, 2\), got \(1, 2\)"):
        ilc.NormBoundedUncertainty(np.eye(2), [[0.1, 0.0]], [[0.1], [0.1]])
    with pytest.raises(ValueError, match="radius"):
        ilc.NormBoundedUncertainty(np.eye(2), np.eye(2), [[0.1], [0.1]], radius=-1)
