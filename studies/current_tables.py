"""Copy each study's current results (its ``summary.md``) into its README, with where and when they were made.

    python -m studies.current_tables            # rewrites the <!-- current:STUDY --> blocks of the READMEs

It also writes each study's ``<!-- methods:STUDY -->`` block: the other algorithms of a registry beside the
paper's on the quick grid (`studies.methods_tables`).

For each study the folder in `CURRENT` is summarised again (`summarise`), and the block says the folder, the
commit and masker that made it, and whether it is stale (`studies.provenance`). A README without the markers
gets the block right under its title. Everything below a block was measured before it and says so.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from armear_jax._blocks import replace_block, write_atomic

HERE = Path(__file__).resolve().parent

CURRENT = {  # study -> its results folder (relative to studies/<study>/)
    "ssl": "results/quick-lab",
    "enhancement": "results/wer-lab",  # the stratified WER grid (its first 12 of 24 groups, each noise type twice)
    "min_wer": "results/quick-lab",
    "overall": "results/quick-lab",
    "streaming": "results/quick-lab",  # three tables: ssl.csv, enhancement.csv, moving.csv
    "pose_heldout": "results/heldout-lab",  # the expected-SDR objective and its poses on held-out scenes
    "pose_selected": "results/selected-lab",  # the search with its rendered check, on fresh held-out scenes
}
RESULTS = {"streaming": "ssl.csv", "pose_heldout": "agreement.csv",  # says a folder has results (else results.csv)
           "pose_selected": "agreement.csv"}
DIRECTORIES = {"pose_heldout": "pose_optimisation",  # a study whose folder is another study's (else its name)
               "pose_selected": "pose_optimisation"}


def _summarise(study: str, folder: Path) -> str:
    if study == "ssl":
        from studies.ssl.summary import summarise
    elif study == "enhancement":
        from studies.enhancement.summary import summarise
    elif study == "min_wer":
        from studies.min_wer.summary import summarise
    elif study == "streaming":
        from studies.streaming.summary import summarise

        return summarise(folder)
    elif study == "pose_heldout":
        from studies.pose_optimisation.heldout_summary import summarise

        return summarise(folder)
    elif study == "pose_selected":
        from studies.pose_optimisation.selected_summary import summarise

        return summarise(folder)
    else:
        from studies.overall.summary import summarise
    return summarise(folder / "results.csv", folder)


def block(study: str) -> str | None:
    """The Markdown block of `study`, or None when its folder has no results yet."""
    from studies.provenance import staleness

    folder = HERE / DIRECTORIES.get(study, study) / CURRENT[study]
    if not (folder / RESULTS.get(study, "results.csv")).is_file():
        return None
    record = {}
    if (folder / "provenance.json").is_file():
        record = json.loads((folder / "provenance.json").read_text())
    stale = staleness(folder, study)
    reproduced = {}
    if (folder / "reproduced.json").is_file():
        reproduced = json.loads((folder / "reproduced.json").read_text())
    since = (f"reproduced exactly at {reproduced['commit']} ({reproduced.get('rows', '?')} rows re-run, "
             "`studies.reproduce`), no change to the code they describe since" if reproduced.get("commit")
             else "no change to the code they describe since")
    head = (f"Current results: `{CURRENT[study]}`, commit {record.get('commit', 'unknown')}, realism "
            f"{record.get('realism', 'unknown')}, masker sha256 {record.get('masker_sha256', 'unknown')}; "
            + (f"**stale** ({stale})." if stale else f"current ({since})."))
    return head + "\n\n" + _summarise(study, folder).strip()


def write_readmes() -> list[Path]:
    changed = []
    for study in CURRENT:
        text_block = block(study)
        if text_block is None:
            continue
        readme = HERE / DIRECTORIES.get(study, study) / "README.md"
        text = original = readme.read_text()
        start, end = f"<!-- current:{study} -->", f"<!-- /current:{study} -->"
        replaced = replace_block(text, start, end, text_block)
        if replaced is not None:
            text = replaced
        else:
            title, _, body = text.partition("\n")
            text = (f"{title}\n\n## Current results (test speakers, test noise realisations, `lab`)\n\n{start}\n"
                    f"{text_block}\n{end}\n\nThe sections below were measured before the speaker and noise splits (their "
                    f"speech and noise overlapped the masker's training data) and are kept as history.\n{body}")
        text = _with_methods(study, text, end)
        if text != original and write_atomic(readme, text):
            changed.append(readme)
    return changed


def _with_methods(study: str, text: str, after: str) -> str:
    """`text` with its ``<!-- methods:STUDY -->`` block (`studies.methods_tables`) rewritten, or added under
    the `after` marker's line; unchanged for a study without other methods' results."""
    from studies import methods_tables

    if study not in methods_tables.METHODS or (body := methods_tables.block(study)) is None:
        return text
    start, end = f"<!-- methods:{study} -->", f"<!-- /methods:{study} -->"
    if (replaced := replace_block(text, start, end, body)) is not None:
        return replaced
    head, marker, rest = text.partition(after)
    return (f"{head}{marker}\n\n### Other algorithms on the quick grid\n\n{start}\n{body}\n{end}{rest}"
            if marker else text)


def main(argv=None) -> int:
    argparse.ArgumentParser(description=__doc__.split("\n")[0]).parse_args(argv)
    for path in write_readmes():
        print("rewrote", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
