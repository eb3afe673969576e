"""Runtime control, ROS-free: the two-mass model (eq. 7), the LQ servo design (eq. 10-12), the
sampled control law, the reference profiles and the supervisor (safe mode, limits, resume)."""
