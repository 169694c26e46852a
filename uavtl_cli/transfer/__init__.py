"""Transfer to mmWave by teacher advice (docs/model.md, section 10): the known-space memory, the
advised learner and weight transfer."""
