"""Rigid-body dynamics of the mechanism kinds that declare the "dynamics" capability: the
actuator forces (or torques) a trajectory needs (`inverse.py`), written twice — the paper's
Lagrangian (eq. 9) from the kind's energies, and the principle of virtual work over the kind's
rigid bodies (Newton-Euler wrenches) — and tested equal; the paper's trajectories
(`trajectories.py`). Pure functions over numpy arrays: no clocks, no I/O."""
