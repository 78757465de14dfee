"""Geometry shared by the planner and the predictor.

  lgpjax.geometry.forecast  :class:`HumanForecast`, the one thing the planner reads of a human
                            (ground truth from a recording, or a predictor's output).
"""

from lgpjax.geometry.forecast import CarryInterval, HumanForecast

__all__ = ["CarryInterval", "HumanForecast"]
