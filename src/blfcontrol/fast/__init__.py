"""Compiled fast paths (Numba) for the closed-form models.

:mod:`blfcontrol.fast.two_link` runs the sampled-data closed loop of the two-link arm and a
real-time controller step in compiled code. They implement the same equations as the reference
path (:mod:`blfcontrol.controllers.blf`, :mod:`blfcontrol.simulate`); the tests hold the two to
1e-9 rad on the paper's run. The reference path stays the readable definition; the fast path is
what runs by default where it applies (see :func:`blfcontrol.fast.two_link.supports`).
"""
