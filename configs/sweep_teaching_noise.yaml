# The teaching study against the robot camera's depth noise (Section VI), as
# sweep_teaching_pause.yaml does for the pause threshold:
#   devjax sweep configs/sweep_teaching_noise.yaml --stages 1,2,4 --reuse runs/paper
base: paper.yaml
set: [teaching.tutors=100, teaching.budget=24]
grid:
  teaching.robot_depth_noise: [0.0, 0.01, 0.02]
