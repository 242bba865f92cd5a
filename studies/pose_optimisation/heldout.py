"""The held-out pose study: does the expected-SDR objective rank poses as the rendered metric does, and does the
pose it picks beat the paper's heuristic, on scenes it was not developed on (`scenes.heldout_scenes`)?

Per scene (its agreement SNR cycles through -5, 0, 5, 10 dB with the scene index):
1. poses: the paper's IK pose (`arm.listening_pose`), the expected-SDR optimum (`optimise_pose`, objective
   "expected", `EXPECTED_CONFIG`, from the paper's pose and random ones), Stat. 1-3, and five random safe
   perturbations of the paper's pose (N(0, 0.35 rad) per joint): ten poses, the last eight never seen by an
   optimiser;
2. every pose's three objectives ("sinr", "sdr" at their defaults, "expected" at `EXPECTED_ORDER` and
   `EXPECTED_BINS`) and the time the expected objective takes per pose;
3. the reference: the rendered oracle-mask MVDR SI-SDR at mic 16 (`rendered_si_sdr`: 3 s of a test sentence, the
   renderer's order and tail, the links' scattering and the floors) under `DRAWS` independent realisations of
   the late reverberation, one row per pose with every draw, so the summary can show how stable their mean is;
4. the gains: the paper's pose and the expected-SDR pose rendered with `room.render` under the realism
   preset (mic errors, converter and ego-noise included) with two test sentences at -5, 0, 5, 10 dB; oracle- and
   DNN-mask MVDR (reference mic 16), SI-SDR against the speech image, Whisper base WER (DNN masks).
Two resumable CSVs (`studies/store.py`): ``agreement.csv`` and ``gains.csv``.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path

import numpy as np

from studies.pose_optimisation.scenes import PoseStudyScene, development_scenes, heldout_scenes

AGREEMENT_FIELDS = ["scene", "pose", "split", "snr_db", "distance", "size", "rt60", "noises", "sinr_db", "sdr_db",
                    "expected_db", "expected_ms", "draws_db", "q_deg"]
GAIN_FIELDS = ["scene", "snr_db", "device", "masks", "split", "distance", "rt60", "si_sdr_db", "wer", "words",
               "text", "q_deg"]
AGREEMENT_SNRS = (-5.0, 0.0, 5.0, 10.0)
GAIN_SNRS = (-5.0, 0.0, 5.0, 10.0)
GAIN_DEVICES = ("paper", "expected")
DRAWS = 8  # realisations of the late reverberation per pose
REFERENCE_SECONDS = 3.0
PERTURBATIONS, PERTURBATION_RAD = 5, 0.35
SPLITS = {"heldout": heldout_scenes, "development": development_scenes}


def _paper_pose(model, world, environment):
    from armear_jax import arm as A

    face = np.asarray(world.face)
    look = A.named_pose("face_detection").copy()
    look[0] = -np.arctan2(face[1], face[0])
    return A.listening_pose(model, face, look, environment)


def _perturbed(model, q, environment, seed: int) -> list[np.ndarray]:
    from armear_jax import arm as A

    rng, out = np.random.default_rng(seed), []
    for _ in range(400):
        candidate = q + rng.normal(0.0, PERTURBATION_RAD, 7)
        if A.check_pose(model, candidate, environment).ok:
            out.append(candidate)
        if len(out) == PERTURBATIONS:
            break
    return out


@functools.cache
def _render():
    """`rendered_si_sdr` over a batch of poses ``[P, 7] -> [P]``, jitted once."""
    import jax

    from armear_jax import pose_optimisation as O

    return jax.jit(jax.vmap(O.rendered_si_sdr, in_axes=(None, 0, None)))


class HeldoutStudy:
    """The arm, the masker and Whisper, built once."""

    def __init__(self, realism, asr: bool = True):
        from armear_jax import arm as A
        from armear_jax import pipeline as P

        self.realism, self.model, self.masker = realism, A.build_arm(), P.dnn_masker()
        self.transcriber = None
        if asr:
            from armear_jax.asr import Transcriber

            self.transcriber = Transcriber()

    def poses(self, scene: PoseStudyScene, world, expected_scene) -> dict[str, np.ndarray]:
        from armear_jax import arm as A
        from armear_jax import pose_optimisation as O

        environment = dataclasses.replace(world.environment, talker=world.face)
        paper = _paper_pose(self.model, world, environment)
        if paper.q is None:
            raise RuntimeError(f"no paper pose: {paper.reason}")
        optimum = O.optimise_pose(self.model, expected_scene, environment, paper.q[None],
                                  config=O.EXPECTED_CONFIG)
        if optimum.q is None:
            raise RuntimeError("no expected-SDR pose passed the safety checks")
        poses = {"paper": paper.q, "expected": optimum.q, **{f"stat_{k}": A.named_pose(f"stat_{k}") for k in (1, 2, 3)}}
        for k, q in enumerate(_perturbed(self.model, paper.q, environment, 1000 + scene.index)):
            poses[f"perturbed_{k + 1}"] = q
        return poses

    def agreement(self, scene: PoseStudyScene, world, poses: dict, expected_scene) -> list[dict]:
        import jax.numpy as jnp

        from armear_jax import pose_optimisation as O
        from studies.evaluation_data import segment

        qs = jnp.asarray(np.stack(list(poses.values())), jnp.float32)
        proxy_scene = O.pose_scene(world.scene, realism=self.realism)
        sinr, sdr = (np.asarray(O.score_poses(self.model, qs, proxy_scene, o)) for o in ("sinr", "sdr"))
        expected = O.score_poses(self.model, qs, expected_scene, "expected").block_until_ready()
        start = time.perf_counter()
        expected = np.asarray(O.score_poses(self.model, qs, expected_scene, "expected").block_until_ready())
        per_pose_ms = (time.perf_counter() - start) / len(qs) * 1e3
        speech = segment(scene.index % 30)[0][: int(REFERENCE_SECONDS * 16000)]
        draws = np.stack([np.asarray(_render()(self.model, qs, O.rendered_objective(
            world.scene, expected_scene, speech, seconds=REFERENCE_SECONDS, order=world.scene.order,
            seed=70_000 + 100 * scene.index + r))) for r in range(DRAWS)], axis=1)  # [P, R]
        return [dict(pose=name, sinr_db=float(sinr[k]) + world.scene.snr_db, sdr_db=float(sdr[k]),
                     expected_db=float(expected[k]), expected_ms=per_pose_ms,
                     draws_db=" ".join(f"{v:.3f}" for v in draws[k]),
                     q_deg=" ".join(f"{v:.3f}" for v in np.rad2deg(poses[name]))) for k, name in enumerate(poses)]

    def gains(self, scene: PoseStudyScene, world, poses: dict, devices=GAIN_DEVICES) -> list[dict]:
        import jax.numpy as jnp

        import armear_jax as aj
        from armear_jax import pipeline as P
        from armear_jax import room as R
        from armear_jax.datasets import embedded_speech
        from armear_jax.metrics import word_error_rate

        test = embedded_speech("test")
        voices = sorted({u.voice for u in test})
        pool = [u for u in test if u.voice == voices[scene.index % len(voices)]]
        a, b = pool[(2 * scene.index) % len(pool)], pool[(2 * scene.index + 1) % len(pool)]
        speech, text = np.concatenate([a.load(), np.zeros(4800, np.float32), b.load()]), f"{a.text} {b.text}"
        devices = {name: R.ArmDevice(tuple(poses[name])) for name in devices}
        ref, rows, heard = aj.REFERENCE_MIC, [], []
        for snr in GAIN_SNRS:
            rendered = R.render(dataclasses.replace(world.scene, snr_db=snr), devices, speech, reference="paper",
                                realism=self.realism)
            for name, r in rendered.items():
                mixture = r.speech + r.noise
                recording = P.Recording(mixture, np.zeros(7), r.speech, r.noise)
                spectrum = aj.stft(jnp.asarray(mixture))
                for masks, masker in (("oracle", P.oracle_masker), ("dnn", self.masker)):
                    out, _ = P.enhance(spectrum, masker(recording, spectrum), ref, mixture.shape[-1])
                    row = dict(snr_db=snr, device=name, masks=masks, si_sdr_db=float(aj.si_sdr(out, r.speech[ref])),
                               words=len(text.split()), q_deg=" ".join(f"{v:.3f}" for v in np.rad2deg(poses[name])),
                               wer="", text="")
                    rows.append(row)
                    if masks == "dnn":
                        heard.append((row, out))
        said = ([""] * len(heard) if self.transcriber is None else
                self.transcriber.transcribe_many([np.asarray(c, np.float32) for _, c in heard]))
        for (row, _), words in zip(heard, said, strict=True):
            row["text"] = words
            row["wer"] = "" if self.transcriber is None else float(word_error_rate(text, words)[1])
        return rows


def run(out: Path, split: str = "heldout", count: int = 24, realism: str = "lab", asr: bool = True,
        gains: bool = True, start: int = 0) -> Path:
    """Run (or resume) scenes `start` .. `count` - 1 of `split` into `out` (``agreement.csv``, ``gains.csv``;
    disjoint spans run side by side write CSVs that concatenate); returns `out`."""
    from armear_jax import pose_optimisation as O
    from studies.folders import claim
    from studies.store import ResultStore

    preset = claim(out, realism)
    agreement = ResultStore(out / "agreement.csv", AGREEMENT_FIELDS, key_size=2)
    gain_store = ResultStore(out / "gains.csv", GAIN_FIELDS, key_size=4)
    study, began = HeldoutStudy(preset, asr), time.perf_counter()
    scenes = SPLITS[split](count)[start:]
    for k, scene in enumerate(scenes):
        agreement_done = agreement.done(scene.name, "paper")
        gains_done = not gains or gain_store.done(scene.name, GAIN_SNRS[-1], GAIN_DEVICES[-1], "dnn")
        if agreement_done and gains_done:
            continue
        t = time.perf_counter()
        snr = AGREEMENT_SNRS[scene.index % len(AGREEMENT_SNRS)]
        world = scene.world(snr)
        base = dict(scene=scene.name, split=scene.split, distance=round(scene.distance, 3), rt60=round(scene.rt60, 3))
        expected_scene = O.pose_scene(world.scene, directivity=True, realism=preset, order=O.EXPECTED_ORDER,
                                      freqs=O.EXPECTED_BINS)
        try:
            if agreement_done:  # resume at the poses recorded
                recorded = {r["pose"]: np.deg2rad(np.array(r["q_deg"].split(), float))
                            for r in agreement.rows() if r["scene"] == scene.name}
                poses = recorded
            else:
                poses = study.poses(scene, world, expected_scene)
                rows = study.agreement(scene, world, poses, expected_scene)
                extra = dict(base, snr_db=snr, size=" ".join(f"{v:.2f}" for v in scene.size),
                             noises=";".join(f"{kind}@{' '.join(f'{v:.2f}' for v in p)}" for kind, p, _ in scene.noises))
                agreement.add_many([dict(extra, **row) for row in rows])
            if not gains_done:
                gain_store.add_many([dict(base, scene=scene.name, **row) for row in study.gains(scene, world, poses)])
        except RuntimeError as error:
            print(f"[{k + 1}/{len(scenes)}] {scene.name}: skipped ({error})", flush=True)
            continue
        elapsed = time.perf_counter() - began
        print(f"[{k + 1}/{len(scenes)}] {scene.name} ({scene.distance:.2f} m, RT60 {scene.rt60:.2f} s): "
              f"{time.perf_counter() - t:.0f} s (elapsed {elapsed / 60:.1f} min)", flush=True)
    return out

