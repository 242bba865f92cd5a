"""The paper's overall-system experiment (the whole pipeline) in simulation."""
