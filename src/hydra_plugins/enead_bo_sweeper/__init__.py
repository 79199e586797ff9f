"""EneAD's multi-objective Bayesian-optimisation sweeper for Hydra (``hydra/sweeper=enead_bo``).

Discovery imports this package and ``config``: both import only Hydra and dataclasses. The
engine (enead.tuning) is imported when a sweep starts.
"""
