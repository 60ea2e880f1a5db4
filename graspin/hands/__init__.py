"""Hands: finger chains from URDF, MJCF or a Pinocchio model, and the example hands."""
