"""Human-motion prediction for lgpjax (MaxEnt IRL task policy, goal-conditioned motion RNN).

The package is filled by the prediction issue of the roadmap; the planner does not import it.
"""
