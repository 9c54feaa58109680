"""Narrow, version-guarded fixes for the LeRobot release this plugin is built against (see each module)."""
