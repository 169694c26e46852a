"""Transfer to mmWave by teacher advice (spec 10): the known-space memory, the advised
learner and weight transfer."""
