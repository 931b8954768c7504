"""The functional core: mechanisms, rig model, sensors, trajectories, estimation, evaluation. Pure functions over numpy arrays; no clocks, no I/O beyond reading a rig file."""
