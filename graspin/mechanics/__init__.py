"""Mechanics: the linearised grasp equations, the stiffness and the quasi-static solver."""
