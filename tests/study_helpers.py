"""Helpers shared by the study tests (tests/test_study_*.py)."""

import csv


def write_csv(path, fields, rows):
    """Write `rows` (dicts) under a header of `fields` to `path`, and return `path`."""
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    return path
