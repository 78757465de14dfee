"""lgpjax: JAX-accelerated Dynamic Logic-Geometric Programming for human-robot collaboration.

Subpackages:
  lgpjax.symbolic  PDDL parsing, grounding, all tie-shortest skeletons, symbol deduction.
  lgpjax.nlp       batched trajectory NLPs: augmented-Lagrangian Gauss-Newton in JAX, IPOPT baseline.
  lgpjax.data      MoGaze-format data: loader, seeded generator, segments, scene, human model.
  lgpjax.geometry  the planner's 2-D scene (locations, chairs, agents), regions, HumanForecast.
"""

__version__ = "0.1.0"
