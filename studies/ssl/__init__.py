"""The paper's SSL experiment: `python -m studies.ssl --grid quick|paper`."""
