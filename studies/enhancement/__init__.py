"""The paper's enhancement experiment (SI-SDR and WER per device) in simulation."""
