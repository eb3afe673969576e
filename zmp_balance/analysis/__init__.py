"""Offline analysis (``zmp_analysis``): zeros, the waterbed bound, closed-loop simulation, the
one-mass/two-mass comparison, plots and the command-line interface."""
