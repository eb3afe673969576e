"""Runtime control, ROS-free: the two-mass model (eq. 7), the LQ servo design (eq. 10-12), the
sampled control law, the reference profiles, the supervisor (safe mode, limits, resume) and
the whole controller a node wraps (:class:`~zmp_balance.control.controller.BalanceController`)."""
