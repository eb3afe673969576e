"""Plants the controller balances, ROS-free: one interface (:mod:`zmp_balance.plants.base`),
engines behind it (:mod:`zmp_balance.plants.point_mass`: the two point masses of eq. 7)."""
