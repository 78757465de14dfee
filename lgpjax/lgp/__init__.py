"""Logic-geometric programming: from data segments and skeletons to trajectory NLPs.

  lgpjax.lgp.segment_problem  the symbolic problem of a MoGaze segment (DESIGN.md section 2).
  lgpjax.lgp.skeleton_nlp     the trajectory NLP of a skeleton in a scene (DESIGN.md sections 3-4).
"""

from lgpjax.lgp.segment_problem import segment_problem
from lgpjax.lgp.skeleton_nlp import PhaseDurations, skeleton_nlp

__all__ = ["PhaseDurations", "segment_problem", "skeleton_nlp"]
