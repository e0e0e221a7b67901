"""The plants' mathematical models as plain functions and classes (no simulation state, no I/O).

Both the host's design computations (:mod:`smctl.resolve`: nominal gains and inertia) and the
simulated plants (:mod:`smctl.sim.plants`) use them.
"""
