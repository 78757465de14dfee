"""MoGaze-format data: exact loader, seeded generator, segments, scene and human model."""
