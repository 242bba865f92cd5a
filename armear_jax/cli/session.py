"""The simulated run of the whole system, once for `armear demo` and `armear run --backend sim`: draw the
setting, build the world and its backends, `pipeline.run_pipeline`, evaluate against the simulation's truth
(SI-SDR, WER, DoA and face errors), write the summary, report and audio (`cli.session_output`) and, for the
demo, the figures. Also the loaders of the masker, Whisper and the face detector that the real run shares.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path

__all__ = ["SimulatedSetup", "load_masker", "load_transcriber", "load_detector", "evaluate_simulated",
           "run_simulated"]


@dataclasses.dataclass(frozen=True)
class SimulatedSetup:
    """The simulated room and methods of a run (`simulation.draw_setting` draws what is None from `seed`).

    Attributes:
      seed, snr_db, noise, talker_doa, noise_doa, talker_distance: the scene (deg, m; SNR on sub-array A).
      realism: "lab" or "ideal" (`room.realism.realism_preset`).
      masks: "dnn" (the BLSTM, `weights` or the shipped model) or "oracle" (IRMs from the clean images).
      asr: transcribe with Whisper base.
    """

    seed: int = 0
    snr_db: float = 0.0
    noise: str | None = None
    talker_doa: float | None = None
    noise_doa: float | None = None
    talker_distance: float = 1.5
    realism: str = "lab"
    masks: str = "dnn"
    weights: Path | None = None
    asr: bool = True


def load_masker(masks: str, weights=None):
    """The oracle masker or the BLSTM (`weights`, default the shipped model); ValueError if it cannot load."""
    from armear_jax import pipeline as P

    if masks == "oracle":
        return P.oracle_masker
    try:
        return P.dnn_masker(weights)
    except (FileNotFoundError, ValueError) as error:
        raise ValueError(f"cannot load the mask network: {error}") from None


def load_transcriber(asr: bool):
    """Whisper base, or None without ASR; RuntimeError with a readable message when it cannot load."""
    if not asr:
        return None
    from armear_jax.asr import Transcriber

    try:
        return Transcriber()
    except (FileNotFoundError, ImportError, ValueError) as error:
        raise RuntimeError(f"cannot load Whisper ({error}); pass --no-asr to run without ASR.") from None


def load_detector():
    """MediaPipe's face detector; RuntimeError naming the fix when its models are missing."""
    from armear_jax.vision import FaceDetector

    try:
        return FaceDetector()
    except (FileNotFoundError, ValueError) as error:
        raise RuntimeError(f"cannot load the face detector ({error}); `armear fetch-models` puts the models into the "
                           "local cache.") from None


def evaluate_simulated(result, setting, masker, transcriber, beamformer: str) -> dict:
    """The truth-based parts of a simulated run's summary (keyword arguments of `session_report.summarise`):
    SI-SDR of mic 16 and of the beamformer at the start and final poses against the speech image, and Whisper's
    transcripts of those signals with their WER against the setting's text."""
    import armear_jax as aj
    from armear_jax import pipeline as P
    from armear_jax.session_report import Asr, SiSdr, Transcript

    ref, first, second = aj.REFERENCE_MIC, result.first, result.second
    final = second if second is not None else first
    spectrum = aj.stft(first.audio)
    start_output, _ = P.enhance(spectrum, masker(first, spectrum), result.reference, first.audio.shape[-1],
                                beamformer)
    si = SiSdr(mic16_start=float(aj.si_sdr(first.audio[ref], first.speech[ref])),
               mvdr_start=float(aj.si_sdr(start_output, first.speech[result.reference])),
               mic16_listening=None if second is None else float(aj.si_sdr(second.audio[ref], second.speech[ref])),
               mvdr_final=float(aj.si_sdr(result.enhanced, final.speech[result.reference])))
    texts = dict.fromkeys(("mic16_start", "mic16_listening", "mvdr_final"))
    if transcriber is not None:
        texts["mic16_start"] = transcriber.transcribe(first.audio[ref])
        texts["mic16_listening"] = None if second is None else transcriber.transcribe(second.audio[ref])
        texts["mvdr_final"] = result.transcript
    asr = Asr(setting.text, **{name: None if text is None else
                               Transcript(text, float(aj.word_error_rate(setting.text, text)[1]))
                               for name, text in texts.items()})
    return {"si_sdr_db": si, "asr": asr}


def run_simulated(command: str, setup: SimulatedSetup, config, out: Path,
                  draw: Callable | None = None) -> int:
    """Run the system once in simulation and write its summary, report and audio to `out`; `config` is the
    `PipelineConfig` (its environment is replaced by the world's), `draw(out, world, result, model, localiser)`
    draws figures (the demo). Prints each stage as it starts. Returns the exit code: 0 ok, 1 the run stopped early
    or a model could not load, 2 the mask weights could not be read."""
    from armear_jax.cli.session_output import clock, finish

    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("GLOG_minloglevel", "2")  # MediaPipe's C++ start-up chatter
    prog = f"armear {command}"
    say, t0 = clock()
    say("loading JAX, MuJoCo, MediaPipe" + (" and Whisper base" if setup.asr else ""))
    from armear_jax import pipeline as P
    from armear_jax import simulation as S
    from armear_jax.room.realism import realism_preset
    from armear_jax.session_report import Scene, summarise

    setting = S.draw_setting(setup.seed, setup.talker_doa, setup.noise_doa, setup.noise)
    world = S.make_world(setting.talker_doa, setting.noise_doa, setting.noise, setup.snr_db, seed=setup.seed,
                         talker_distance=setup.talker_distance)
    config = dataclasses.replace(config, environment=world.environment)
    try:
        masker = load_masker(setup.masks, setup.weights)
        transcriber = load_transcriber(setup.asr)
        detector = load_detector()
    except ValueError as error:
        print(f"{prog}: {error}")
        return 2
    except RuntimeError as error:
        print(f"{prog}: {error}")
        return 1
    arm, microphones, camera, model = S.simulated_backends(world, setting.speech, config.start_q(), seed=setup.seed,
                                                           realism=realism_preset(setup.realism))
    say(f"simulated room: talker at {setting.talker_doa:.0f} deg, {setting.noise} noise at "
        f"{setting.noise_doa:.0f} deg, SNR {setup.snr_db:g} dB, {setup.masks} masks, {setup.realism} realism")
    with camera, detector:
        result = P.run_pipeline(arm, microphones, camera, detector, model, masker, config, transcriber, say)
    say("evaluating; writing the summary, report, audio" + ("" if draw is None else " and figures"))
    scene = Scene(setup.seed, float(setup.snr_db), setup.realism, setting.noise, float(setting.noise_doa),
                  float(setting.talker_doa), float(setup.talker_distance), [u.id for u in setting.utterances],
                  setting.text)
    summary = summarise(result, config, command=command, backend="sim", masks=setup.masks, scene=scene,
                        truth_doa_deg=P.talker_azimuth_deg(world.scene.talker.position), truth_face_m=world.face,
                        executed_seconds=arm.seconds_moving,
                        **evaluate_simulated(result, setting, masker, transcriber, config.beamformer))
    figures = None if draw is None else (lambda folder: draw(folder, world, result, model, config.localiser))
    return finish(out, summary, result, t0, figures)
