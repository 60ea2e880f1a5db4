"""Files: grasp files and configuration tables."""
