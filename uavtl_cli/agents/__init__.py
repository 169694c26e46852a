"""Learning agents: the Lyapunov robust DDQN and the Dueling DDQN benchmark (spec 9)."""
