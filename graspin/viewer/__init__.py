"""The 3-D view of a grasp: a backend-neutral scene, a self-contained HTML file, a live session."""
