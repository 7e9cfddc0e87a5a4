# The paper's configuration (Sections III and IV): every value not written here is the
# default of devjax/run_config.py and the configs it nests (world, camera, perception),
# which are the paper's setting. Stage I: 64 swipes on a graspable 5 cm box, primitives
# from X-means (BIC) on the compact tactile encoding.
seed: 0
backend: auto
stage1:
  n: 64
  object: box5
  channel: compact
