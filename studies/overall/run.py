"""The paper's overall-system experiment in simulation: the whole pipeline, run after run.

Each case is one of the paper's six (speech DoA, noise DoA) configurations, a speech segment, a noise type
and an SNR. The simulated world (`simulation.make_world`: talker 1.5 m away with the face poster, noise
loudspeaker 2 m away, 5 x 5 x 2.75 m room, RT60 0.4 s) serves the microphones, the wrist camera and the arm;
`pipeline.run_pipeline` records at Stat. 1, localises (DNN masks, whitened SRP-PHAT of sub-arrays A+B), turns,
finds the face with MediaPipe and depth, plans and executes the listening pose, records again, and enhances
(DNN-mask MVDR, mic 16). As in the paper, the speech and noise are also recorded separately at the
listening pose for the evaluation: the input SI-SDR and WER are mic 16's at the same pose (unprocessed), the
output's are the MVDR's. Whisper base transcribes both. `--realism` (`studies.folders`) sets the simulated
hardware the microphones record through (`simulation.simulated_backends`).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from armear_jax.grids import azimuth_error_deg
from armear_jax.room.industrial import NOISE_TYPES

KEY = ["case", "speech_doa", "noise_doa", "noise", "segment", "snr_db"]
FIELDS = KEY + ["status", "doa_estimate_deg", "doa_error_deg", "face_error_m", "distance_to_face_m",
                "input_si_sdr_db", "output_si_sdr_db", "oracle_output_si_sdr_db", "start_si_sdr_db",
                "input_wer", "output_wer", "words", "seconds", "seconds_run", "input_text", "output_text"]
PAIRS = ((30.0, 270.0), (60.0, 240.0), (90.0, 340.0), (120.0, 270.0), (140.0, 20.0), (170.0, 300.0))
NOISES = NOISE_TYPES  # the paper's six, in one place: armear_jax.room.industrial
SNRS = (-5.0, 0.0, 5.0, 10.0)


def cases(grid: str) -> list[tuple]:
    """(case 1-6, speech DoA, noise DoA, noise, segment, SNR): "paper" is 6 x 4 segments x 6 types x 4 SNRs;
    "quick" takes one segment and one noise type per configuration and SNR, both in turn."""
    if grid == "paper":
        return [(i + 1, s, d, k, seg, snr) for snr in SNRS for i, (s, d) in enumerate(PAIRS) for seg in range(4)
                for k in NOISES]
    if grid == "quick":
        return [(i + 1, s, d, NOISES[(i + j) % len(NOISES)], i % 4, snr) for j, snr in enumerate(SNRS)
                for i, (s, d) in enumerate(PAIRS)]
    raise ValueError(f"`grid` must be 'quick' or 'paper'; got {grid!r}.")


GRIDS = ("quick", "paper")


class Study:
    """The masker, the face detector and Whisper, built once per run; `realism` (a `room.realism.Realism`,
    None = ideal) is the simulated hardware of every case."""

    def __init__(self, realism=None):
        from armear_jax import pipeline as P
        from armear_jax.asr import Transcriber
        from armear_jax.room.realism import IDEAL
        from armear_jax.vision import FaceDetector

        self.realism = IDEAL if realism is None else realism
        self.masker = P.dnn_masker()
        self.transcriber = Transcriber()
        self.detector = FaceDetector()
        self.speech: dict[int, tuple[np.ndarray, str]] = {}

    def close(self) -> None:
        self.detector.close()

    def run_case(self, case: tuple) -> dict:
        import armear_jax as aj
        from armear_jax import pipeline as P
        from armear_jax import simulation as S
        from studies.enhancement.run import segment_speech

        number, speech_doa, noise_doa, noise, segment, snr = case
        if segment not in self.speech:
            self.speech[segment] = segment_speech(segment)
        speech, text = self.speech[segment]
        t = time.perf_counter()
        seed = number * 100 + segment
        world = S.make_world(speech_doa, noise_doa, noise, snr, seed=seed)
        config = P.PipelineConfig(environment=world.environment)
        arm, microphones, camera, model = S.simulated_backends(world, speech, config.start_q(), seed=seed,
                                                              realism=self.realism)
        with camera:
            result = P.run_pipeline(arm, microphones, camera, self.detector, model, self.masker, config,
                                    self.transcriber)
        ref = aj.REFERENCE_MIC
        final = result.second if result.second is not None else result.first
        unprocessed = final.audio[ref]
        spectrum = aj.stft(final.audio)
        oracle, _ = P.enhance(spectrum, P.oracle_masker(final, spectrum), result.reference, len(unprocessed))
        said = self.transcriber.transcribe(unprocessed)
        truth = P.talker_azimuth_deg(world.scene.talker.position)
        face = result.face
        return dict(
            case=number, speech_doa=speech_doa, noise_doa=noise_doa, noise=noise, segment=segment, snr_db=snr,
            status=result.status, doa_estimate_deg=result.ssl.azimuth_deg,
            doa_error_deg=float(azimuth_error_deg(result.ssl.azimuth_deg, truth)),
            face_error_m="" if face is None else float(np.linalg.norm(face - np.asarray(world.face))),
            distance_to_face_m="" if result.plan is None else result.plan.distance,
            input_si_sdr_db=float(aj.si_sdr(unprocessed, final.speech[ref])),
            output_si_sdr_db=float(aj.si_sdr(result.enhanced, final.speech[result.reference])),
            oracle_output_si_sdr_db=float(aj.si_sdr(oracle, final.speech[result.reference])),
            start_si_sdr_db=float(aj.si_sdr(result.first.audio[ref], result.first.speech[ref])),
            input_wer=float(aj.word_error_rate(text, said)[1]),
            output_wer=float(aj.word_error_rate(text, result.transcript)[1]),
            words=len(text.split()), seconds=len(speech) / aj.SAMPLE_RATE, seconds_run=time.perf_counter() - t,
            input_text=said, output_text=result.transcript)


def run(grid: str, out: Path, limit: int | None = None, realism: str = "lab") -> Path:
    """Run (or resume) `grid` under the `realism` preset, writing ``out/results.csv``; returns its path."""
    from studies.folders import claim
    from studies.store import ResultStore

    preset = claim(out, realism)
    store = ResultStore(out / "results.csv", FIELDS, key_size=len(KEY))
    todo = [c for c in cases(grid)[:limit] if not store.done(*c)]
    print(f"{len(todo)} pipeline runs to do ({len(cases(grid)[:limit]) - len(todo)} done earlier)", flush=True)
    if not todo:
        return store.path
    study = Study(preset)
    start = time.perf_counter()
    try:
        for k, case in enumerate(todo):
            row = study.run_case(case)
            store.add(row)
            elapsed = time.perf_counter() - start
            print(f"[{k + 1}/{len(todo)}] case {case[0]} ({case[1]:g}/{case[2]:g} deg, {case[3]}, {case[5]:g} dB): "
                  f"{row['status']}, DoA error {row['doa_error_deg']:.1f} deg, SI-SDR {row['input_si_sdr_db']:.1f} -> "
                  f"{row['output_si_sdr_db']:.1f} dB, WER {100 * row['input_wer']:.0f} -> {100 * row['output_wer']:.0f} % "
                  f"(ETA {elapsed / (k + 1) * (len(todo) - k - 1) / 60:.1f} min)", flush=True)
    finally:
        study.close()
    return store.path
