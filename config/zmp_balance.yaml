# zmp_balance parameters (ROS 2 parameter file). Use with
#   --ros-args --params-file config/zmp_balance.yaml
# Units are SI (REP 103): kg, m, s, rad, rad/s, rad/s^2, Hz. Every key is in the package's
# parameter schema (zmp_balance/config/schema.py); an unknown key stops a node with an error.

/**:
  ros__parameters:
    # Two-mass inverted pendulum of the paper (Sec. 4.3), shared by controller and simulator.
    robot:
      m1: 30.0          # lower-body point mass [kg]
      m2: 40.0          # upper-body point mass [kg]
      l1: 1.0           # ankle to m1 [m]
      l2: 0.5           # m1 to m2 [m]; 0 is the non-minimum-phase one-mass model
      g: 9.81           # gravity [m/s^2]
    joint_names: [ankle_pitch, waist_pitch]   # [theta1 ankle (lower link from vertical), theta2 waist (upper link relative to lower)]
    support_interval: [-0.05, 0.2]            # foot support along x [heel, toe] [m]
    joint_position_limits: [-0.5, 0.5, -1.5, 1.5]   # [theta1 min, max, theta2 min, max] [rad]
    # Command interface (docs/command_interfaces.md): controller and plant must agree.
    command_interface: acceleration   # 'acceleration', 'velocity' or 'position'
    servo:
      bandwidth_hz: [20.0, 20.0]      # joint servo bandwidth [ankle, waist] [Hz]
      damping_ratio: 0.7              # position servo damping ratio

/**/controller:
  ros__parameters:
    weights:            # output-weighted LQ cost, eq. (11); the paper's values
      W: 1000.0                                     # ZMP output weight
      Q_tilde: [1.0, 1.0, 0.01, 0.01, 5000.0, 1.0]  # diag over [theta1, theta2, dtheta1, dtheta2, z, v]
      R_tilde: [1.0, 0.01]                          # diag over [ddtheta1, ddtheta2]
    design: discrete            # 'discrete' (ZOH at control_rate_hz) or 'continuous'
    control_rate_hz: 500.0      # control loop rate [Hz]
    loop_mode: timer            # 'timer' (at control_rate_hz) or 'on_state' (each joint state)
    acceleration_limits: [10.0, 30.0]   # |command| limits [ddtheta1, ddtheta2] [rad/s^2]
    state_timeout: 0.1          # joint_states or zmp/measured older than this -> safe mode [s]
    safe_mode_damping: 4.0      # safe mode command u = -damping * dtheta [1/s]
    resume_blend_time: 0.2      # blend from the safe command back to the LQ command [s]
    reference_margin: 0.01      # references clamped to support_interval shrunk by this [m]
    diagnostics_rate_hz: 2.0    # diagnostics publishing rate [Hz]
    # Support-aware balance (docs/support_constraints.md).
    balance_mode: lq            # 'lq' (the LQ servo) or 'mpc' (LQ + ZMP-constrained MPC; design discrete)
    mpc:
      zmp_margin: 0.005         # predicted ZMP kept inside support_interval shrunk by this [m] (<= reference_margin - 0.002)
      horizon: 1.2              # prediction over which the constraints are checked [s]
      blocks: [0.002, 0.004, 0.008, 0.016, 0.03, 0.05, 0.08, 0.12, 0.2, 0.3]   # correction held over these [s]
      joint_bounds: [-0.3, 0.3, -0.7, 0.5]    # [theta1 min, max, theta2 min, max] the prediction keeps [rad]
      time_budget: 0.25         # a solve longer than this fraction of the period falls back to LQ
      slack_weight: 10000.0     # exact penalty of a soft-constraint violation [cost per m]
      inject_failure_every: 0   # test hook: every n-th solve fails (LQ fallback); 0: never
    # ZMP input (docs/wrench_input.md): 'point' reads zmp/measured; 'wrench' computes the ZMP
    # from foot force/torque sensors (plant_simulator's foot/wrench: at the ankle, on the sole).
    zmp_source: point
    wrench:
      topics: [foot/wrench]     # WrenchStamped per foot sensor: one foot, or two (double support)
      frame_ids: [foot_ft]      # expected header.frame_id of each (another one is rejected)
      positions: [0.0, 0.0]     # each sensor origin [x, y] in frame_id, flat [x1, y1, x2, y2] [m]
      heights: [0.0]            # each sensor origin above its sole [m]
      min_normal_force: 20.0    # f_z <= this: foot out of contact; f_z < -this: rejected [N]
    # Setpoints (command_interface velocity or position only)
    velocity_limits: [2.0, 4.0]         # |velocity setpoint| limits [dtheta1, dtheta2] [rad/s]
    setpoint_leak_time_constant: 1.0    # pull of the setpoints toward the measured joints [s]; .inf: none
    setpoint_resync_error: 0.05         # resume: restart the setpoints if a joint is this far off [rad]
    servo:
      lead: true                        # add the drives' inverse (uses servo.bandwidth_hz)

/**/plant_simulator:
  ros__parameters:
    physics_rate_hz: 1000.0     # integration rate of theta'' = u [Hz]
    publish_rate_hz: 1000.0     # joint_states and zmp/measured rate [Hz]
    zmp_model: nonlinear        # 'nonlinear' ZMP of the point masses or 'linear' (eq. 7)
    initial_state: [0.0, 0.0, 0.0, 0.0]       # [theta1, theta2 [rad], dtheta1, dtheta2 [rad/s]]
    acceleration_limits: [10.0, 30.0]   # commands (or the servo drives) clipped to these [rad/s^2]
    servo:
      interpolation: linear     # drives move between setpoints: 'linear' or 'hold'
    command_timeout: 0.2        # no command for this long -> joints brought to rest [s]
    timeout_damping: 4.0        # rest command ddtheta = -timeout_damping * dtheta [1/s]
    push:
      impulse: [0.1, 0.0]       # velocity impulse of the ~/push service [rad/s]
    frame_id: base_footprint    # frame of zmp/measured
    noise:
      seed: 0                   # sensor noise seed
      joint_position_std: 0.0   # [rad]
      joint_velocity_std: 0.0   # [rad/s]
      zmp_std: 0.0              # [m]
    point_mass:
      tipping: false            # true: the foot rotates about toe/heel when the ZMP reaches it

/**/setpoint:
  ros__parameters:
    profile: constant           # 'constant' (value), 'step', 'square' or 'sine'
    value: 0.1                  # reference for 'constant' [m]
    amplitude: 0.1              # profile amplitude [m]
    offset: 0.0                 # profile offset [m]
    period: 4.0                 # square/sine period [s]
    step_time: 1.0              # step time after start for 'step' [s]
    rate_hz: 20.0               # publishing rate [Hz]
    frame_id: base_footprint    # frame of zmp/reference
