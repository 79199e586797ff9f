"""Multi-objective Bayesian optimisation of the perception knobs: a random-forest surrogate,
exact 2-D expected hypervolume improvement and the meta-surrogate (work in progress, issue 6)."""
