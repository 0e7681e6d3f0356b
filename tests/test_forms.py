"""A law in the kernels' form (ilc_control.sim.forms): named fields in the kernels' argument order,
checked in one place; the kernel chosen by the form's type, not by a string."""

import numpy as np
import pytest

import ilc_control as ilc
from ilc_control.sim import forms
from ilc_control.sim.engine import Prepared


def test_the_kernels_take_their_forms_fields_in_order():
    forms.check_kernel_arguments()
    for form, kernels in forms._KERNELS.items():
        assert len(kernels) == 2 and form._fields[0] == "A" and form._fields[-1] == "r"


def test_a_swapped_argument_is_found(monkeypatch):
    fields = list(forms.IndirectForm._fields)
    i, j = fields.index("K1"), fields.index("K2")        # two gains of the same shape
    fields[i], fields[j] = fields[j], fields[i]
    namespace: dict = {}
    exec(f"def swapped({', '.join(fields)}, delays): pass", namespace)
    monkeypatch.setitem(forms._KERNELS, forms.IndirectForm, (namespace["swapped"], namespace["swapped"]))
    with pytest.raises(ValueError, match=r"swapped: its leading parameters .*'K2', 'K1'.* are not the fields of IndirectForm"):
        forms.check_kernel_arguments()


@pytest.mark.parametrize("kind, form", [("indirect", forms.IndirectForm), ("direct", forms.DirectForm)])
def test_a_law_is_prepared_in_its_form(kind, form):
    proc = ilc.cases.injection_molding(tau=4)
    law = ilc.cases.paper_gains(2, kind)
    prep = Prepared(proc, law)
    assert type(prep.form) is form and prep.kind == kind
    assert forms.kernels_of(prep.form)[0].__name__.startswith(f"_{kind}_serial")
    # read by name: the fields are the law's own arrays and the predictor's
    np.testing.assert_array_equal(prep.form.A, proc.A)
    np.testing.assert_allclose(prep.form.Atau, np.linalg.matrix_power(proc.A, 4), rtol=1e-13, atol=1e-15)
    L = law.L if kind == "indirect" else law.Ld
    np.testing.assert_allclose(prep.form.AtL, np.linalg.matrix_power(proc.A, 4) @ L, rtol=1e-13, atol=1e-15)
    if kind == "indirect":
        np.testing.assert_array_equal(prep.form.G, law.K2 - law.K1 @ proc.C)
        assert prep.form.lead == 4 and prep.form.start == 0 and prep.form.measured is False
