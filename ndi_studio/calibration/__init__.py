"""Hand-eye calibration of the cell's scanner: ChArUco detection and OpenCV
calibrateHandEye."""

#: the closed-form AX = XB solvers of OpenCV's calibrateHandEye (:data:`.hand_eye.METHODS`)
SOLVERS = ("tsai", "park", "horaud", "andreff", "daniilidis")

