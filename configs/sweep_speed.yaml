# A Stage I study: run it with --stages 1 (the default runs Stage II at every point too).
# The paper's Discussion: a much faster swipe should lose the grasp and release primitives
# (the hand passes before the grasp reflex can close it). The swipe's duration sets the
# hand's speed along the same path: 4 s (the paper), 2 s, 1 s, 0.5 s.
base: paper.yaml
grid:
  world.duration: [4.0, 2.0, 1.0, 0.5]
