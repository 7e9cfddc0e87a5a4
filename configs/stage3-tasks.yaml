# Stage III's measured figures: Tasks 1-3 (Fig. 14), each taught with the naive tutor's
# first demonstration (fast, about 4 s, no pauses, a short low path) and with motionese
# (slower, bigger, a rectangle up-over-down, a pause at each corner). Task 3 over 100
# seeds (placements, tremor, camera noise), as are Tasks 1 and 2; the goal-emulation study
# on 40 goals, the pause sweep on 10 demonstrations a point. The tasks are those of the
# paper configuration (devjax/stages/config.py, PAPER_TASKS), written out.
# The predictors: a Stage II with four times the paper's Stage II.b data (24 random-end and
# 16 in-hand executions of each primitive on each of the 26 objects), fewer learning-curve
# splits and no backend comparison (the curves are not what this run is for). Stage I is
# the paper's.
# Run it with: devjax run configs/stage3-tasks.yaml --out runs/stage3-tasks
seed: 0
backend: cpu
stage1:
  n: 64
  object: box5
  channel: compact
stage2:
  effect_trials: 24
  in_hand_trials: 16
  splits: 5
ml:
  backend: jax
  compare: false
stage3:
  emulation_goals: 40
  sweep_demos: 10
  tasks:
    - name: task1  # move an object to the left (+y, the push direction)
      objects: [box5]
      centres: [[0.0, -0.05]]
      goal: [0.0, 0.05]
      seeds: 100
      success: {min_progress: 0.5}  # and within one object width of the goal
      demos: &demos
        - name: naive
          style: {path: arc, duration: 4.0, height: 0.02, tremor: 0.002}
        - name: motionese
          style: {path: rectangle, duration: 7.0, height: 0.08, pauses: 2, pause_s: 1.2,
                  rounding: 0.1, tremor: 0.002}
    - name: task2  # to the left, 4 cm short of a second object
      objects: [box5, box8]
      centres: [[0.0, -0.06], [0.0, 0.15]]
      goal: [0.0, 0.045]
      seeds: 100
      success: {next_to: 1}  # within one width of the goal, next to box8, box8 kept
      demos: *demos
    - name: task3  # to the other side of a small object, which must stay put
      objects: [box5, box4]
      centres: [[0.0, -0.07], [0.0, 0.0]]
      goal: [0.0, 0.07]
      seeds: 100
      success: {far_side_of: 1}  # past box4, within one width of the goal, box4 kept
      demos:
        - name: naive  # around the small object, on the tutor's side (Fig. 15a)
          style: {path: arc, duration: 4.0, height: 0.10, plane: horizontal, tremor: 0.002}
        - name: motionese
          style: {path: rectangle, duration: 7.0, height: 0.08, pauses: 2, pause_s: 1.2,
                  rounding: 0.1, tremor: 0.002}
