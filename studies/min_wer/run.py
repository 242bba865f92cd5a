"""The paper's minimum WER over reference channels (its last table) in simulation.

The enhancement study's mixtures (`studies.enhancement.run`: same devices, renders and mixing rule), but
each array's MVDR is computed with every one of its 16 mics in turn as the reference, and each output is
transcribed with Whisper base. One row per (mixture, device, masks, reference); `summary.py` takes the
minimum WER over the references per mixture, and also reports fixed mic 16 and the reference picked by the
estimated output SNR (`select_reference`: the paper's future work) from the same rows.

Whisper dominates the cost (16 transcriptions per array and mask kind), so the quick grid takes two speech
DoAs and the DNN masks (as deployed) only; the paper grid (the enhancement paper grid, both masks, 110,592
transcriptions) needs Whisper on a GPU.
"""

from __future__ import annotations

from pathlib import Path

from studies.enhancement import run as E

KEY = E.KEY + ["reference"]
FIELDS = KEY + ["si_sdr_db", "si_sdr_filtered_db", "estimated_pick", "wer", "words", "seconds", "text"]
GRIDS = {"quick": dict(groups=lambda: [g for g in E.groups("quick") if g.noise in ("drill", "mine_noise")],
                       masks=("dnn",)),
         "paper": dict(groups=lambda: E.groups("paper"), masks=("oracle", "dnn"))}


def run_group(study: E.Study, group: E.Group, store, masks) -> int:
    """Every reference's row of every array mixture of `group`; returns how many rows were written."""
    import armear_jax as aj

    cases = [m for m in E.mixtures(study.renderer, group, group.segments, group.snrs) if m.device in E.ARRAYS]
    rows, clips = [], []
    for m, result in zip(cases, study.enhance(cases, every_reference=True), strict=True):
        base = dict(speech_doa=group.speech_doa, segment=m.segment, noise_doa=group.noise_doa, noise=group.noise,
                    snr_db=m.snr_db, device=m.device, words=len(m.text.split()), seconds=m.length / aj.SAMPLE_RATE)
        for kind in masks:
            signals, si, filtered, pick = result[kind]
            for r in range(signals.shape[0]):
                rows.append(dict(base, masks=kind, reference=r + 1, si_sdr_db=float(si[r]),
                                 si_sdr_filtered_db=float(filtered[r]), estimated_pick=int(r == int(pick))))
                clips.append((signals[r, : m.length], m.text))
    return E.transcribe_and_store(study, store, rows, clips)


def run(grid: str, out: Path, batch: int = 10, limit: int | None = None, realism: str = "lab") -> Path:
    """Run (or resume) `grid` under the `realism` preset (`studies.folders`), writing ``out/results.csv``;
    returns its path."""
    from studies.folders import claim
    from studies.store import ResultStore

    preset = claim(out, realism)
    store = ResultStore(out / "results.csv", FIELDS, key_size=len(KEY))
    every, masks = GRIDS[grid]["groups"](), GRIDS[grid]["masks"]
    todo = every[:limit]
    study = E.Study(E.asr_available(True), segments=sorted({s for g in every for s in g.segments}), batch=batch,
                    realism=preset)  # the whole grid's segments, as in `studies.enhancement.run.run`
    if study.transcriber is None:
        raise SystemExit("the minimum-WER study needs Whisper: pip install -e '.[asr]' and armear fetch-models")

    def done(g: E.Group) -> bool:
        return all(store.done(g.speech_doa, seg, g.noise_doa, g.noise, snr, device, kind, r) for seg in g.segments
                   for snr in g.snrs for device in E.ARRAYS for kind in masks for r in range(1, 17))

    E.run_groups(todo, done, lambda g: run_group(study, g, store, masks))
    return store.path
