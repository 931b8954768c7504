"""Loop-closure kinematics of multi-loop mechanisms (tripod-manipulator-kinematics.txt)."""
