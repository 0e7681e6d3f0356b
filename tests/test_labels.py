"""One vocabulary of signal labels across the closed loops, the controllers and a trial's response, and the
reference in the response (issue: what the guide says, the code does).

The check that a label means one signal is python-control's own: ``ct.interconnect`` joins the
controller and the delayed plant by their labels alone, and the loop it builds must be the toolbox's
closed loop, sample for sample.
"""

from __future__ import annotations

import control as ct
import matplotlib
import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.laws.forms import controller_statespace

matplotlib.use("Agg")

LOOPS = {"indirect": ilc.ILCLoop, "direct": ilc.DirectILCLoop}


@pytest.mark.parametrize("tau", [0, 4])
@pytest.mark.parametrize("kind", ["indirect", "direct"])
def test_the_controller_and_the_plant_close_the_loop_by_name(kind, tau):
    proc = ilc.cases.injection_molding(tau=tau)
    law = ilc.cases.paper_gains(2, kind)
    ctrl = controller_statespace(proc, law)
    cl = LOOPS[kind](proc, law).closed_loop()
    learnt = ctrl.input_labels[1]
    assert learnt == cl.input_labels[0] == (f"{'y_r' if kind == 'indirect' else 'u_ff'}" + (f"(t+{tau})" if tau else "") + "[0]")
    assert ctrl.output_labels == ["u[0]"] == proc.delayed_plant.input_labels
    assert ctrl.input_labels[0] == "y[0]" == proc.delayed_plant.output_labels[0] == cl.output_labels[0]
    applied = cl.output_labels[1]
    assert applied == (f"u(t-{tau})[0]" if tau else "u[0]")
    sys = ct.interconnect([proc.delayed_plant, ctrl], inplist=[learnt], outlist=["y[0]", "u[0]"])
    T = np.arange(80)
    ours = np.asarray(ct.impulse_response(cl[:, 0], T).outputs)[:, 0]
    theirs = np.asarray(ct.impulse_response(sys, T).outputs)[:, 0]
    np.testing.assert_allclose(ours[0], theirs[0], atol=1e-12)
    # the command issued at t reaches the plant tau samples later: the closed loop's u(t-tau)
    np.testing.assert_allclose(ours[1, tau:], theirs[1, :len(T) - tau], atol=1e-12)
    assert np.max(np.abs(theirs[1])) > 0.5          # a response, not two zeros


def test_the_delay_free_model_names_the_same_signals():
    proc = ilc.cases.injection_molding(tau=4)
    for kind, learnt in (("indirect", "y_r[0]"), ("direct", "u_ff[0]")):
        cl = LOOPS[kind](proc, ilc.cases.paper_gains(2, kind)).closed_loop("delay_free")
        assert cl.input_labels == [learnt, "d[0]"] and cl.output_labels == ["y[0]", "u[0]"]


def test_a_trial_response_carries_the_reference(tmp_path):
    proc = ilc.cases.injection_molding(tau=4)
    res = ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "indirect")).run(trials=4)
    r = res.response(2)
    assert isinstance(r, ct.TimeResponseData)
    assert r.output_labels == ["y[0]"] and r.input_labels == ["u(t-4)[0]"] and r.reference_labels == ["r[0]"]
    np.testing.assert_array_equal(r.reference, proc.reference)
    np.testing.assert_allclose(r.error, proc.reference - res.outputs[2], atol=0)
    np.testing.assert_array_equal(r.outputs, res.outputs[2])     # python-control's fields unchanged
    import matplotlib.pyplot as plt
    plt.close("all")        # python-control draws into the current figure: not another test's
    frame = r.to_pandas()
    assert list(frame.columns) == ["time", "u(t-4)[0]", "y[0]", "r[0]"]
    np.testing.assert_array_equal(frame["r[0]"].to_numpy(), proc.reference)
    cplt = r.plot()
    ax = next(a for a in np.ravel(cplt.axes) if "y[0]" in a.get_ylabel())
    drawn = [line for line in ax.get_lines() if line.get_label() == "r[0]"]
    assert len(drawn) == 1
    np.testing.assert_array_equal(drawn[0].get_ydata(), proc.reference)


def test_a_two_channel_response_keeps_its_channels():
    proc = ilc.cases.batch_reactor()
    inner = ilc.design_inner_loop(proc, model="delay_free")
    law = ilc.design_indirect_ilc(proc, inner)
    res = ilc.ILCLoop(proc, law).run(trials=2)
    r = res.response(1)
    assert r.output_labels == ["y[0]", "y[1]"] and r.reference_labels == ["r[0]", "r[1]"]
    assert r.reference.shape == r.outputs.shape == (2, proc.samples)
    np.testing.assert_array_equal(r.reference, proc.reference)
