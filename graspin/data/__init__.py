"""Data files shipped with graspin: the bundled default grasp."""
