"""LeRobot policies for IRIS."""
