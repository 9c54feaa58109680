"""LeRobot teleoperators of this package: hand-guided (kinesthetic) teaching of IRIS."""
