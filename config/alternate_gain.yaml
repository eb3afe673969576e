# A second controller tuning (used by the tests): a lighter ZMP output weight and a softer
# integral weight than the paper's, so the gain K differs visibly. Robot and limits stay as in
# zmp_balance.yaml (defaults).
/**/controller:
  ros__parameters:
    weights:
      W: 200.0                                      # ZMP output weight (paper: 1000)
      Q_tilde: [1.0, 4.0, 0.01, 0.01, 1000.0, 1.0]  # diag over [theta1, theta2, dtheta1, dtheta2, z, v]
      R_tilde: [1.0, 0.02]                          # diag over [ddtheta1, ddtheta2]
    control_rate_hz: 500.0      # [Hz]
