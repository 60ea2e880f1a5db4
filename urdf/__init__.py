"""Bundled hands (URDF: Cutkosky & Wright's fingers, composite hands; MJCF: small grippers).

Installed as graspin.urdf.
"""
