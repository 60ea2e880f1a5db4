"""Hands shipped with graspin (URDF: Cutkosky & Wright's fingers, composite hands; MJCF: grippers).

Installed as graspin.urdf.
"""
