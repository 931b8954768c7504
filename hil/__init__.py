"""Hardware-in-the-loop bench for IMU-based direct kinematics of parallel mechanisms."""

__version__ = "0.1.0"
