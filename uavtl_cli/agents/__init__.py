"""Learning agents: the Lyapunov robust DDQN and the Dueling DDQN benchmark
(docs/model.md, section 9)."""
