"""Approximate analytic stance solutions (AAS) of SLIP (:mod:`~slipcas.maps.approx.slip`) and TD-SLIP
(:mod:`~slipcas.maps.approx.tdslip`), and their shared option handling (:mod:`~slipcas.maps.approx.common`)."""
