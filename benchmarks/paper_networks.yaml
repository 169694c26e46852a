# The paper's networks and targets, everything else uavtl's default: the configuration of the
# training-time target of docs/performance.md ("a paper-setting robust DDQN run at sub6
# completes in <= 20 minutes"), timed and measured under this setting (docs/results.md, "The
# paper's settings"). The paper's Q widths (64-64-32), one Q_D, Q_C's n-step targets uncut,
# uniform training starts: the paper's computation per training step. The shipped default adds
# a twin Q_D, twice the Q widths, the trace cut and 30 % long starts, which cost time per step
# and steps per run (docs/training.md, docs/performance.md). Everything else is the default: the
# learning rates, failure price and position features that replaced the paper's where those
# failed, so the timed run learns as the default does.
#
# Not the paper's whole setting: that is the learner preset "paper" (`--learner paper`,
# uavtl_cli/presets/paper.yaml), which also sets the paper's learning rates, raw positions, no
# failure price, the inverse-distance start and the dueling agent's values.
#
#   uavtl train --band sub6 --env highrise --episodes 5000 --seed 0 \
#       --config benchmarks/paper_networks.yaml --name highrise-robust-paper-s0
long_start_share: 0.0
robust:
  q_hidden: [64, 64, 32]
  twin_constraint: false
  cost_trace_cut: null
