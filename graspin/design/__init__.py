"""Designing the grasp stiffness: joint servo gains Kq that give the object a target K.

The inverse of :mod:`graspin.mechanics.stiffness` (Cutkosky & Kao 1989; Chen & Kao 2000):
:mod:`.target` says what K is wanted, :mod:`.stiffness_map` is K(Kq) with its derivative,
:mod:`.least_squares` the bounded least-squares design, :mod:`.cct` the exact conservative
congruence path, :mod:`.result` what comes back and :mod:`.api` the entry point.
"""
