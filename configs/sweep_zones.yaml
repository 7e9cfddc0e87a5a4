# A Stage I study: run it with --stages 1 (the default runs Stage II at every point too).
# The paper's Discussion: with one tactile zone (palm and finger contact merged into one
# bit) there should be fewer than four primitives.
base: paper.yaml
grid:
  stage1.zones: [separate, merged]
