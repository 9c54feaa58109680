"""LeRobot robots of this package: IRIS."""
