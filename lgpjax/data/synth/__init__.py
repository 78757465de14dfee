"""Synthetic MoGaze-format data: the seeded generator, motion synthesis, 2-D paths, the writer.

  lgpjax.data.synth.generator  plans a dataset (scenes, object starts, task stretches).
  lgpjax.data.synth.motion     turns one plan into 120 Hz human and object motion.
  lgpjax.data.synth.paths2d    2-D walking paths around discs.
  lgpjax.data.synth.writer     writes recordings and scene XML in the MoGaze layout.
"""
