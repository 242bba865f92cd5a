"""The paper's enhancement experiment (its SI-SDR and WER tables) in simulation; `studies.min_wer` reuses it.

Devices: Optim. (the arm at the paper's listening pose for the talker: `arm.listening_pose` from the
face-detection view turned to the face, the face position known), Stat. 1-3 (the arm's named static poses),
Stat. 4 (`room.square_array`, a conventional 4 x 4 array off the arm) and the shotgun mic at Optim.'s end
effector, aimed at the face. Speech: four segments (two test sentences of one voice each, about 5 s) from
the paper's four speech DoAs at 1.5 m; noise: each of the six types from the paper's noise DoAs at 2 m. Room
5 x 5 x 2.75 m, RT60 0.4 s, image sources to order 6 plus the diffuse tail. The image of every source at every
device is rendered once and mixed per case with the paper's rule (the noise gain from sub-array A of Optim.,
the same for every device). Each array runs the mask-based MVDR with oracle and DNN masks; the shotgun is its
raw signal (the paper lists it with the DNN rows). SI-SDR is against the speech image at the reference mic;
WER is Whisper base on the output (left empty where Whisper is not installed, as on the GPU machine).
A batch of mixtures runs through one jitted, vmapped call (STFT, masks, SCMs, weights for every reference,
iSTFT, SI-SDR), so the GPU machine runs the paper grid this way.

The grid is `studies.enhancement.grid`, the mixtures and the enhancer `studies.enhancement.pipeline`; this module
runs them and writes the rows, and its names stay importable from here (`studies.min_wer.run` and the others use
them as ``run.X``).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

# Re-exported: the grid and the pipeline, as `studies.enhancement.run.X` for the studies and tests that use them.
from studies.enhancement.grid import (
    ARRAYS as ARRAYS,
    DEVICES as DEVICES,
    FACE_HEIGHT as FACE_HEIGHT,
    GRIDS as GRIDS,
    NOISE_DISTANCE as NOISE_DISTANCE,
    NOISE_DOAS as NOISE_DOAS,
    NOISE_HEIGHT as NOISE_HEIGHT,
    NOISES as NOISES,
    QUICK as QUICK,
    SNRS as SNRS,
    SPEECH_DISTANCE as SPEECH_DISTANCE,
    SPEECH_DOAS as SPEECH_DOAS,
    Group as Group,
    groups as groups,
)
from studies.enhancement.pipeline import (
    Enhancer as Enhancer,
    Mixture as Mixture,
    Renderer as Renderer,
    Study as Study,
    mixtures as mixtures,
    segment_speech as segment_speech,
)

KEY = ["speech_doa", "segment", "noise_doa", "noise", "snr_db", "device", "masks"]
FIELDS = KEY + ["reference", "si_sdr_db", "si_sdr_filtered_db", "input_si_sdr_db", "wer", "words", "seconds",
                "text"]


def _si_sdr(estimate: np.ndarray, reference: np.ndarray) -> float:
    import armear_jax as aj

    return float(aj.si_sdr(np.asarray(estimate, np.float32), np.asarray(reference, np.float32)))


def _word_error(text: str, said: str) -> float:
    from armear_jax.metrics import word_error_rate

    return float(word_error_rate(text, said)[1])


def run_group(study: Study, group: Group, store, snrs) -> int:
    """Every row of `group` at the reference mic 16; returns how many rows were written."""
    import armear_jax as aj

    cases = mixtures(study.renderer, group, group.segments, snrs)
    arrays = [m for m in cases if m.device != "shotgun"]
    enhanced = dict(zip((id(m) for m in arrays), study.enhance(arrays, every_reference=False)))
    rows, clips = [], []
    ref = aj.REFERENCE_MIC
    for m in cases:
        n = m.length
        base = dict(speech_doa=group.speech_doa, segment=m.segment, noise_doa=group.noise_doa, noise=group.noise,
                    snr_db=m.snr_db, device=m.device, words=len(m.text.split()), seconds=n / aj.SAMPLE_RATE)
        if m.device == "shotgun":
            mixture = (m.speech + m.noise)[0, :n]
            si = _si_sdr(mixture, m.speech[0, :n])
            rows.append(dict(base, masks="none", reference=1, si_sdr_db=si, si_sdr_filtered_db=si, input_si_sdr_db=si))
            clips.append((mixture, m.text))
            continue
        unprocessed = _si_sdr((m.speech + m.noise)[ref, :n], m.speech[ref, :n])
        for masks, (signals, si, filtered, _) in enhanced[id(m)].items():
            rows.append(dict(base, masks=masks, reference=ref + 1, si_sdr_db=float(si[0]),
                             si_sdr_filtered_db=float(filtered[0]), input_si_sdr_db=unprocessed))
            clips.append((signals[0, :n], m.text))
    return transcribe_and_store(study, store, rows, clips)


def transcribe_and_store(study: Study, store, rows: list[dict], clips: list[tuple[np.ndarray, str]]) -> int:
    """Transcribe each row's clip (row i owns clip i), score the WER against its text and store the rows."""
    texts = study.transcribe([clip for clip, _ in clips])
    for row, said, (_, text) in zip(rows, texts, clips, strict=True):
        row["text"] = said
        row["wer"] = _word_error(text, said) if study.transcriber is not None else ""
    store.add_many(rows)
    return len(rows)


def asr_available(asr: bool) -> bool:
    """Whether to transcribe: `asr` asked for and faster-whisper installed (else a note, and SI-SDR only)."""
    if not asr:
        return False
    try:
        import faster_whisper  # noqa: F401
    except ImportError:
        print("faster-whisper is not installed here: SI-SDR only, the WER column stays empty", flush=True)
        return False
    return True


def group_done(store, group: Group, snrs) -> bool:
    """Whether every row of `group` (each device, its mask kinds, each segment and SNR) is in `store`."""
    return all(store.done(group.speech_doa, seg, group.noise_doa, group.noise, snr, device, masks)
               for seg in group.segments for snr in snrs for device in DEVICES
               for masks in (("none",) if device == "shotgun" else ("oracle", "dnn")))


def run_groups(todo: list[Group], done, work) -> None:
    """`work(group)` (returns the rows it wrote) for every group of `todo` that is not `done(group)`, printing
    progress with an ETA; a group whose devices cannot be built (RuntimeError) is skipped with the reason."""
    start, ran, written = time.perf_counter(), 0, 0
    for k, group in enumerate(todo):
        label = f"[{k + 1}/{len(todo)}] speech {group.speech_doa:g}, noise {group.noise_doa:g} {group.noise}"
        if done(group):
            print(f"{label}: done earlier", flush=True)
            continue
        t = time.perf_counter()
        try:
            written += work(group)
        except RuntimeError as error:
            print(f"{label}: skipped ({error})", flush=True)
            continue
        ran += 1
        elapsed = time.perf_counter() - start
        print(f"{label}: {time.perf_counter() - t:.1f} s, {written} rows (elapsed {elapsed / 60:.1f} min, "
              f"ETA {elapsed / ran * (len(todo) - k - 1) / 60:.1f} min)", flush=True)


def run(grid: str, out: Path, asr: bool = True, batch: int = 20, limit: int | None = None,
        realism: str = "lab", snrs=None, beamformer: str = "mvdr") -> Path:
    """Run (or resume) `grid` under the `realism` preset (only its `snrs`, if given) with the named
    `beamformer` (`armear_jax.BEAMFORMERS`; the paper's MVDR by default), writing ``out/results.csv``; returns
    its path."""
    from studies.folders import claim, claim_methods
    from studies.store import ResultStore

    preset = claim(out, realism)
    claim_methods(out, {"beamformer": beamformer}, {"beamformer": "mvdr"})
    store = ResultStore(out / "results.csv", FIELDS, key_size=len(KEY))
    every = groups(grid)
    todo = every[:limit]
    if snrs is not None:
        todo = [dataclasses.replace(g, snrs=tuple(s for s in g.snrs if s in snrs)) for g in todo]
    # the renders are padded to the grid's longest segment and the noise is drawn at that length, so the renderer
    # takes the whole grid's segments: a row is the same whatever --limit a run (or a resumed run) had
    study = Study(asr_available(asr), segments=sorted({s for g in every for s in g.segments}), batch=batch,
                  realism=preset, beamformer=beamformer)
    run_groups(todo, lambda g: group_done(store, g, g.snrs), lambda g: run_group(study, g, store, g.snrs))
    return store.path
