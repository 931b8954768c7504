"""Pose estimation from raw IMU and potentiometer samples.

Orientation filters (``accel``, ``complementary``, ``kalman``), the linear
least-squares pose with sensor fusion (``lls``), one estimator configuration
(``config``) and the whole chain in batch and streaming form (``pipeline``).
Angles are in degrees inside the filters (the units of the paper's Q and R),
radians inside the kinematics.
"""
