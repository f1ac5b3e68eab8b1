"""Offline studies of the behaviour cores: the monitor's Monte Carlo evaluation over simulated runs."""
