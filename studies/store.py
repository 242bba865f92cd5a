"""A resumable results table for studies: one CSV row per finished measurement, appended and flushed
to disk as it is made, so a killed run loses at most the row being written and resumes where it stopped.

Rows are keyed; on load a repeated key keeps its first row (nothing is counted twice) and a torn last
line (the process died mid-write) is dropped.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path


class ResultStore:
    """Rows with `fields` (the first `key_size` are the key) in `path`; `done(key)`, `add(row)`, `rows()`."""

    def __init__(self, path, fields: list[str], key_size: int):
        self.path, self.fields, self.key_size = Path(path), list(fields), key_size
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._rows: dict[tuple, dict] = {}
        if self.path.exists():
            self._load()
        else:
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(self.fields)

    def _load(self) -> None:
        with open(self.path, newline="") as f:
            lines = f.read().splitlines()
        header = next(csv.reader(lines[:1]), None)
        if header != self.fields:
            raise ValueError(f"{self.path} has columns {header}; this study writes {self.fields}. "
                             "Use another --out or delete the file to start again.")
        good = [lines[0]]
        for line in lines[1:]:
            values = next(csv.reader([line]), [])
            if len(values) != len(self.fields):
                continue  # a torn last line
            row = dict(zip(self.fields, values))
            self._rows.setdefault(self._key(row), row)
            good.append(line)
        if len(good) != len(lines):  # rewrite without the torn line, atomically
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text("\n".join(good) + "\n")
            os.replace(tmp, self.path)

    def _key(self, row: dict) -> tuple:
        return tuple(str(row[k]) for k in self.fields[: self.key_size])

    def done(self, *key) -> bool:
        return tuple(str(k) for k in key) in self._rows

    def add(self, row: dict) -> None:
        self.add_many([row])

    def add_many(self, rows: list[dict]) -> None:
        """Append the rows whose keys are new, with one flush and fsync for all of them."""
        fresh = {}
        for row in rows:
            fresh.setdefault(self._key(row), row)
        fresh = {k: r for k, r in fresh.items() if k not in self._rows}
        if not fresh:
            return
        with open(self.path, "a", newline="") as f:
            csv.writer(f).writerows([row[k] for k in self.fields] for row in fresh.values())
            f.flush()
            os.fsync(f.fileno())
        for key, row in fresh.items():
            self._rows[key] = {k: str(row[k]) for k in self.fields}

    def rows(self) -> list[dict]:
        return list(self._rows.values())
