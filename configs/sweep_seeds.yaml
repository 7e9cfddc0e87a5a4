# A Stage I study: run it with --stages 1 (the default runs Stage II at every point too).
# The issue's check of Stage I: the four primitives from the compact tactile channel across
# ten seeds at the paper's N = 64. At N = 10,000 add `stage1.n=10000 stage1.perceive=false`
# on the command line (tactile channels only: on a CPU the camera would dominate; ~9 min a
# seed on 2 cores, docs/stage1-findings.md), or run it on a GPU with the camera.
base: paper.yaml
grid:
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
