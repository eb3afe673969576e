"""Thin rclpy adapters of the control core: ``controller``, ``plant_simulator``, ``setpoint``.

Each module has a ``main()`` (the console script) and runs as ``python -m
zmp_balance.nodes.<name> --ros-args ...``. Nothing here holds control logic: see
``zmp_balance.control.supervisor``, ``zmp_balance.plants`` and
``zmp_balance.control.reference``.
"""
