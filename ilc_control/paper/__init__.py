"""The paper's case study as one application of the toolbox: the injection-molding process and
its published gains (:mod:`.cases`), the simulations (:mod:`.specs`), the designs
(:mod:`.designs`), the claims (:mod:`.claims`), the figures, the report and
:func:`ilc_control.paper.reproduce.reproduce`."""
