"""Plants the controller balances, ROS-free: a :class:`~zmp_balance.plants.plant.Plant` is a
physics × a drive, built by :func:`~zmp_balance.plants.plant.make_plant`. The physics interface
is :mod:`zmp_balance.plants.base`; the physics are the point masses of eq. 7
(:mod:`zmp_balance.plants.point_mass`: per plane a bolted foot, :mod:`zmp_balance.plants.planar`,
or one that tips, :mod:`zmp_balance.plants.tipping`) and MuJoCo's rigid bodies
(:mod:`zmp_balance.plants.mujoco`); the drives are in :mod:`zmp_balance.plants.drives`."""
