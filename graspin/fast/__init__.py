"""The compiled fast path: stiffness of many grasps of one layout."""
