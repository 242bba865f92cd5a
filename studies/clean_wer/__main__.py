"""Clean-speech WER of Whisper base per voice of the embedded set, with 95 % cluster-bootstrap intervals.

    python -m studies.clean_wer                 # writes studies/clean_wer/results/results.csv and README.md

Each voice's utterances are joined (0.3 s apart) into chunks of at most 25 s, transcribed in one batched pass
(Whisper pads every call to 30 s) and scored per chunk; the interval resamples chunks. The test voices'
chunks are the studies' segments' sentences: their WER is the floor under the enhancement tables.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
GAP = np.zeros(4800, np.float32)


def chunks(utterances, seconds: float = 25.0):
    """Consecutive utterances joined into clips of at most `seconds`: ``[(audio [N], text)]``."""
    out, parts, texts = [], [], []
    for u in utterances:
        audio = u.load()
        if parts and sum(map(len, parts)) + len(GAP) + len(audio) > seconds * 16000:
            out.append((np.concatenate(parts), " ".join(texts)))
            parts, texts = [], []
        parts += ([GAP] if parts else []) + [audio]
        texts.append(u.text)
    if parts:
        out.append((np.concatenate(parts), " ".join(texts)))
    return out


def run(out: Path) -> Path:
    from armear_jax import datasets as D
    from armear_jax import splits
    from armear_jax.asr import Transcriber
    from armear_jax.metrics import word_error_rate
    from studies.folders import _commit

    transcriber = Transcriber()
    rows = []
    for split in splits.SPLITS:
        for voice in splits.VOICES[split]:
            clips = chunks([u for u in D.embedded_speech(split) if u.voice == voice])
            said = transcriber.transcribe_many([a for a, _ in clips])
            for k, ((audio, text), hyp) in enumerate(zip(clips, said, strict=True)):
                per, _ = word_error_rate(text, hyp)
                rows.append(dict(voice=voice, split=split, chunk=k, seconds=round(len(audio) / 16000, 2),
                                 words=len(text.split()), wer=float(per[0]), text=hyp))
            print(f"{voice}: {len(clips)} chunks", file=sys.stderr, flush=True)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.csv"
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)
    (out / "provenance.json").write_text(f'{{"commit": "{_commit()}", "model": "whisper base, beam 5"}}\n')
    return path


def table(path: Path) -> str:
    from studies.stats import bootstrap_ratio, format_interval

    with Path(path).open() as f:
        rows = list(csv.DictReader(f))
    lines = ["| voice | split | words | WER % [95 % CI] |", "|---|---|---|---|"]
    for voice in dict.fromkeys(r["voice"] for r in rows):
        mine = [r for r in rows if r["voice"] == voice]
        words = np.array([float(r["words"]) for r in mine])
        errors = np.array([float(r["wer"]) for r in mine]) * words
        wer = [100 * v for v in bootstrap_ratio(errors, words)]
        lines.append(f"| {voice} | {mine[0]['split']} | {int(words.sum())} | {format_interval(*wer)} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=HERE / "results")
    parser.add_argument("--summary-only", action="store_true", help="only rebuild the README from results.csv")
    args = parser.parse_args(argv)
    path = args.out / "results.csv" if args.summary_only else run(args.out)
    text = table(path)
    readme = HERE / "README.md"
    readme.write_text("# Clean-speech WER per voice (Whisper base)\n\n" + (__doc__.split("\n\n", 2)[2]).strip()
                      + "\n\n" + text + "\n\nRe-run: `python -m studies.clean_wer`.\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
