"""The pose-optimisation study: `python -m studies.pose_optimisation --grid quick|full`."""
