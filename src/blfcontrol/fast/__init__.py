"""Compiled closed loops (Numba), made of the components' compiled forms.

Each component carries its compiled form next to its NumPy form, in its own module (a barrier in
:mod:`blfcontrol.barriers`, a trajectory in :mod:`blfcontrol.trajectories`, a robot model in its
module under :mod:`blfcontrol.models`, the controller's equations in
:mod:`blfcontrol.controllers.equations`, the actuator, encoder and disturbances in theirs). The
loops here only compose them: :mod:`~blfcontrol.fast.sampled` (the sampled-data loop),
:mod:`~blfcontrol.fast.continuous` (the continuous-time right-hand side and its integration) and
:mod:`~blfcontrol.fast.realtime` (the real-time step). :mod:`blfcontrol.paths` decides when they
run; the tests hold them to the reference path.
"""
