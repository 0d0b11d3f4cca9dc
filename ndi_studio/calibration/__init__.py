"""Hand-eye calibration of the cell's scanner: ChArUco detection and OpenCV
calibrateHandEye."""
