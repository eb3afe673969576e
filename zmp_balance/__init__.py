"""zmp_balance: ZMP feedback balance control of a humanoid with a two-mass inverted pendulum.

The package root is the ROS-free control core (numpy, scipy); ``zmp_balance.nodes`` holds the
thin rclpy adapters. Method: Napoleon, Nakaura and Sampei, "Balance Control Analysis of Humanoid
Robot based on ZMP Feedback Control".
"""

__version__ = "0.1.0"
