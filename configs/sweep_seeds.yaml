# A Stage I study: run it with --stages 1 (the default runs Stage II at every point too).
# The issue's check of Stage I: the four primitives from the compact tactile channel across
# ten seeds at the paper's N = 64. At N = 10,000 add `stage1.n=10000` on the command line
# (with the camera: ~17 min a seed on 2 cores, of which the camera ~5; add
# `stage1.perceive=false` for the tactile channels alone; docs/stage1-findings.md), or run it
# on a GPU.
base: paper.yaml
grid:
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
