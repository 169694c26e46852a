# The paper's computation per training step, for the training-time target of docs/performance.md ("a paper-setting robust
# DDQN run at sub6 completes in <= 20 minutes"): the paper's Q widths (64-64-32), one Q_D, Q_C's
# n-step targets uncut, uniform training starts. The shipped default adds a twin Q_D, twice the
# Q widths, the trace cut and 30 % long starts, which cost time per step and steps per run
# (docs/training.md, docs/performance.md). Everything else is the default: the learning rates,
# failure price and position features that replaced the paper's where those failed.
#
#   uavtl train --band sub6 --env highrise --episodes 5000 --seed 0 \
#       --config benchmarks/paper_settings.yaml --name highrise-robust-paper-s0
long_start_share: 0.0
robust:
  q_hidden: [64, 64, 32]
  twin_constraint: false
  cost_trace_cut: null
