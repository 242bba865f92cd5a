"""The paper's minimum WER over reference channels in simulation."""
