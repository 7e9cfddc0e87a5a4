# The paper's configuration (Sections III and IV): every value not written here is the
# default of devjax/stages/config.py and the configs it nests (world, camera, perception),
# which are the paper's setting. Stage I: 64 swipes on a graspable 5 cm box, primitives
# from the compact tactile encoding clustered by Weka's XMeans at Weka's defaults (the
# paper's tool, footnote 4: 2 start centres, one improve-structure round, at most 4
# clusters, Weka's seed 10; kernels/xmeans_weka.py), with the uncapped criteria beside it
# in the report. Stage II: the primitives on the 26 library objects, 50 random object
# splits per learning-curve point, RBF SVMs by the jitted kernels (ml.backend: sklearn for
# the reference).
seed: 0
backend: auto
stage1:
  n: 64
  object: box5
  channel: compact
  criterion: weka
  kmax: 4
  max_rounds: 1
  weka_seed: 10
stage2:
  splits: 50
ml:
  backend: jax
