# Learner preset "paper": every training hyper-parameter as Fontanesi et al. print it ("A
# Transfer Learning Approach for UAV Path Design with Connectivity Outage Constraint"), each with
# its place in the paper: a section, table or appendix with its LaTeX label, or the sentence.
#
#   uavtl train --band sub6 --learner paper --name paper-teacher
#
# Nothing here is tuned. Some printed values are known to fail in uavtl (the constant policy
# rate 1e-6 and the dueling rate 0.01; docs/model.md, section 13, and docs/training.md): they are
# kept, since this file is the paper's setting, not a working one. uavtl's default is the
# "tuned" preset.
#
# Only the keys the paper prints are set; a key it does not print keeps uavtl's default, listed
# below as a comment ("not printed in the paper: uavtl's default"). Run length and bookkeeping
# are not set either, so --episodes, a transfer's "the teacher's" episodes and the reproduce
# profiles keep theirs: the paper trains episodes: 5000 (section "Numerical Results", label
# NumericalResults: "executed for a number of 5000 episodes") and evaluates on
# final_eval_episodes: 500 ("averaged over 500 evaluation episodes"), uavtl's defaults both.
#
# algo: not set: the preset holds the paper's values for both agents (robust and dueling
#   sections below); --algo picks one.
# seed, torch_threads, policy_process: not hyper-parameters (how a run is computed).
# checkpoint_every, eval_every, eval_starts: not printed in the paper: uavtl's default.
# select_starts: not printed in the paper (it keeps the final weights only): uavtl's default.
#   It is evaluation only: it scores separate starts and keeps best.pt beside the final
#   weights, draws no training randomness and changes no training.

# The state is the UAV's position q_n (section "Problem Formulation as CMDP", label
# ProblemFormulationCMDP: "the space state consisting of the UAV positions"): the raw
# position, no Fourier features.
position_octaves: 0

# Training starts: Algorithm 1 (label alg:SafeDDQN) initialises each episode's q_0 in S \ S_O
# and the paper describes no other start distribution (its evaluation starts are "chosen
# randomly in the flying area", section NumericalResults): uniform, no long-mission share.
long_start_share: 0.0
# long_start_min_steps: not printed in the paper: uavtl's default (inert with a share of 0).

# Table "Hyperparameters utilized in the simulation environment" (label
# table:HyperParameters), robust-DDQN.
n_step: 10  # N_1, n-STEP
discount: 0.99  # alpha, Discount Factor
batch_size: 32  # |B|, Minibatch Size
priority_eta: 0.9  # eta, Priority Sample Weight (eq. label eq:priority)

# Algorithm 1 (label alg:SafeDDQN): "In each iteration the agent takes action a_n ... and
# perform a DDQN update": one update per environment step.
train_every: 1
# learning_starts: not printed in the paper: uavtl's default.
# priority_exponent (priority_alpha before format 2), priority_beta_start, priority_beta_end: not
#   printed in the paper (eq. label eq:priority gives only the window's priority): uavtl's default.

robust:
  replay_size: 200000  # H, Replay Memory Size (table:HyperParameters)

  # Table "Networks Structure in robust-DDQN Algorithm" (label
  # table:NeuralNetworkParameters): Reward and Cost 1e-4, Policy 1e-6, one rate each, no
  # schedule (appendix A, label SafeDQN_Implementation: "The learning rate is reported in
  # Table ..."): constant rates.
  q_lr: 1.0e-4
  q_lr_end: null
  policy_lr: 1.0e-6
  policy_lr_end: null

  # Appendix A (label SafeDQN_Implementation): "The Cost and Constraint Cost layers ... have
  # respectively 64, 64, 32 and 4 nodes" (4: the actions' output layer).
  q_hidden: [64, 64, 32]
  # Appendix A: "The policy network ... with respectively 512, 256, 128, 128, 64, 64, 32 nodes".
  policy_hidden: [512, 256, 128, 128, 64, 64, 32]

  # Appendix A: "The policy networks weights are updated each 5 episodes, while the Cost and
  # Constraint Cost's ones each 25 episodes" (the target copies).
  policy_target_every: 5
  q_target_every: 25

  # Appendix A: "Weights of the policy network are initialized using the inverse distance from
  # the UAV location to the destination ... so that pi_hat(.|q_n) approximates 1/|q' - q_F|,
  # where q' is the next state after taking action a_n": pi(a|q) ~ 1/|q'_a - q_F|, normalised
  # over the actions (uavtl_cli/agents/initial_fits.py).
  init: paper
  # init_steps: not printed in the paper: uavtl's default (the supervised steps of that fit).
  # init_temperature_m: not used with init: paper (the distance-seeking start's temperature).

  # The cost network learns the cost c alone: the targets y^c of eq. label eq:targetValue sum
  # c (eq. label eq:C_Nstep), and the failures d enter only the constraint (eq. label
  # eq:CMDP_opt_problem): no failure price in Q_C.
  failure_cost: 0.0

  # The constraint's n-step sums discount d by alpha (eq. label eq:D_Nstep: d_{n:n+N_1} =
  # sum_i alpha^i d_{n+1+i}) and so does Q_T (section "Lyapunov Approach DDQN", label
  # SafeLyapunovDQN: Q_T(q_n) = sum_t alpha^(t-m)): null = alpha. The budget of eq. label
  # eq:maxFailures_CMDP counts failures undiscounted, which is what uavtl's default 1.0 follows.
  constraint_discount: null

  # Q_C is a plain network: "Let Q_D(q_n, a; theta_D), Q_C(q_n, a, theta_C) be the
  # parameterized evaluation networks" (label SafeLyapunovDQN): no free-space prior.
  q_c_residual: false
  # One constraint network Q_D, theta_D (same sentence): no twin.
  twin_constraint: false
  # The targets of eqs. labels eq:targetValue and eq:targetValue_constraint are whole
  # N_1-step sums: no cut.
  cost_trace_cut: null

dueling:
  # Appendix B (label DDQN_Implementation): "a Dueling architecture with input layer, four
  # hidden layers ... trained with Adam optimizer to minimize the MSE. The learning rate is
  # kept 0.01. The number of neurons of the hidden layers are 512, 256, 128 and 128."
  lr: 0.01
  hidden: [512, 256, 128, 128]
  loss: mse
  # Appendix B: "The replay memory and memory C for the transfer learning have size 100,000."
  replay_size: 100000
  # Appendix B: "At mmWave we encourage exploration through Gaussian noise N(0, 0.1) to the
  # weights of the network": at mmWave only. A preset applies to both bands, and the paper's
  # dueling agents are sub6 teachers first, so it is 0 here (the sub6 setting); a mmWave
  # dueling run at the paper's setting adds `--config` with `dueling: {param_noise_std: 0.1}`.
  param_noise_std: 0.0
  # The paper has no Boltzmann draws: off, for a transfer learner too (whose uavtl default is 1).
  explore_temperature: 0.0
  # explore_temperature_fraction: inert with explore_temperature 0.
  # target_every: not printed in the paper: uavtl's default.
  # epsilon_start, epsilon_end, epsilon_fraction: not printed in the paper: uavtl's default.
