"""Thin rclpy adapters of the control core: ``controller``, ``plant_simulator``, ``setpoint``.

Each module has a ``main()`` (the console script) and runs as ``python -m
zmp_balance.nodes.<name> --ros-args ...``. Nothing here holds control logic: see
``zmp_balance.control.controller`` (``BalanceController``), ``zmp_balance.plants`` (``Plant``,
``PlantMonitor``) and ``zmp_balance.control.reference``.
"""
