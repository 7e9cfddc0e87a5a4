# The paper's open question (Section VI): what the robot's pause threshold does to the
# teaching. One teaching study (stage 4) per threshold, on the paper configuration's
# predictors. Run with the stages of a finished paper run reused (only stage 4 runs):
#   devjax sweep configs/sweep_teaching_pause.yaml --stages 1,2,4 --reuse runs/paper
# summary.csv: per threshold and tutor rule, the share of tutors who succeeded, the median
# attempts to success and the attempt teaching became appropriate.
base: paper.yaml
set: [teaching.tutors=100, teaching.budget=24]
grid:
  teaching.robot_pause_s: [0.25, 0.5, 1.0, 1.5, 2.0]
