# Stage II on 200 objects: the 26 library objects and 174 random ones drawn from the same
# span (objects.random_objects: box and sphere sizes, yaws, cylinders, masses), to see how
# the learning curves of Figs. 11 and 12 go on past the paper's ~20 training objects.
# Stage I is the paper's (run with --stages 1,2). Three affordance and four effect trials
# per object and primitive (an outcome is mostly the object's, not the placement's: more
# objects teach more than more trials), 20 test objects held out per split.
seed: 0
backend: auto
stage1:
  n: 64
  object: box5
stage2:
  random_objects: 174
  object_seed: 0
  affordance_trials: 3
  effect_trials: 4
  test_objects: 20
  train_sizes: [2, 5, 10, 20, 50, 100, 180]
  splits: 20
ml:
  backend: jax
  compare: false
