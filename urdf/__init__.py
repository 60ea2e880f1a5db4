"""Hands shipped with graspin (URDF: the seed's fingers, composite hands; MJCF: small grippers).

Installed as graspin.urdf.
"""
