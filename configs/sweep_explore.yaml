# Issue 51's study: random exploration against each active rule (stages/stage2/active.py) at
# the paper's Stage II budget and at ten times it, 10 seeds each, learning curves in
# executions on held-out objects (the exploration study, stage 5; docs/active-exploration.md).
# Stage I runs once per point, then the study on its primitives:
#   devjax sweep configs/sweep_explore.yaml --stages 1,5
# or one point on its own:
#   devjax run configs/paper.yaml --stages 1,5 exploration.budget_scale=10
# On 2 cores the paper's budget takes about 40 min (25,000 executions); ten times it is
# about ten times that: a run for a card (benchmarks/run_gpu.sh) or many cores.
# summary.csv: per rule and primitive the final affordance accuracy and effect error, the
# share of the budget at which the rule reached random's final effect error, its overhead.
base: paper.yaml
grid:
  exploration.budget_scale: [1, 10]
