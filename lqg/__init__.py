"""LQG control of the semi-active hydraulic shock damper (paper Section 5).

Modules: :mod:`lqg.design_model` (linearisation, invariants, scaling, ZOH),
:mod:`lqg.weights` (Bryson, paper Eq. 59), :mod:`lqg.riccati` (checked dlqr/dlqe),
:mod:`lqg.kalman` (filter forms, sensor noise), :mod:`lqg.controller` (laws, K_r,
loop assembly), :mod:`lqg.semiactive` (clipped-optimal valve mapping) and
:mod:`lqg.design` (:func:`design_lqg` -> :class:`LQGDesign`). Import from the
submodules; this package imports nothing heavy on its own.
"""
