# The paper's Discussion: with one tactile zone (palm and finger contact merged into one
# bit) there should be fewer than four primitives.
base: paper.yaml
grid:
  stage1.zones: [separate, merged]
