import numpy as np
import pytest

import ilc_control as ilc


@pytest.mark.parametrize("case", [1, 2, 3])
@pytest.mark.parametrize("law", ["indirect", "direct"])
def test_paper_gains_fit_the_process(case, law):
    g = ilc.cases.paper_gains(case, law)
    g.check(ilc.cases.injection_molding())
    assert "Section 5" in g.source and f"Case {case}" in g.source


def test_some_published_numbers():
    g = ilc.cases.paper_gains(3, "direct")
    np.testing.assert_array_equal(g.Kd1, [[-1.3507, -0.8744]])
    np.testing.assert_array_equal(g.Ld, [[0.7617], [-0.6018]])
    assert ilc.cases.paper_gains(2, "indirect").K3[0, 0] == 0.2799
    assert ilc.cases.PAPER_LEVELS[3]["gamma"] == 32.1822


def test_bad_case_or_law():
    with pytest.raises(ValueError, match="case"):
        ilc.cases.paper_gains(4, "direct")
    with pytest.raises(ValueError, match="law"):
        ilc.cases.paper_gains(1, "sideways")


def test_gain_shapes_are_checked():
    proc = ilc.cases.injection_molding()
    g = ilc.IndirectGains(L=[1, 2, 3], K1=1, K2=[1, 2], K3=1, K4=1)
    with pytest.raises(ilc.DimensionError, match=r"L: expected shape \(2, 1\) for this process, got \(3, 1\)"):
        ilc.ILCLoop(proc, g)
    with pytest.raises(ValueError, match="finite"):
        ilc.DirectGains(Ld=[1, np.nan], Kd1=[1, 2], Kd2=1, Kd3=1)
