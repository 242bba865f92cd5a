"""The pose-optimisation study: is the gradient-optimised pose better than the paper's IK pose,
the static poses, the square array and the shotgun mic, on the real metrics of rendered mixtures?

For each geometry (talker DoA, distance, face height; noise DoA and type) the study
1. finds the paper's heuristic listening pose (`arm.listening_pose`) and three gradient-optimised poses
   (`pose_optimisation.optimise_pose`): 16 starts x 200 steps from the paper's pose and random ones on the
   narrow-band SINR proxy and on the distortion-aware SDR proxy (optimised for the 0 dB scene), and a
   refinement of those three poses on the rendered objective (`rendered_si_sdr`: 1 s of a training
   sentence, the renderer's image order, the mean over two diffuse-tail realisations of its own, 0 dB);
2. renders the room once for every device (order 6 + the diffuse tail, RT60 0.4 s; the paper's mixing
   rule: the noise gain from sub-array A, the same for every device) with two test sentences;
3. at each SNR: oracle- and DNN-mask MVDR (reference mic 16) for the 16-mic devices, the raw shotgun
   signal, SI-SDR against the speech image at the reference, Whisper base WER (DNN masks, as deployed);
   the reference-mic choice on the optimised pose: fixed 16, the estimated-output-SNR pick, and the oracle
   best of all 16 by SI-SDR; both proxy scores of every device at that SNR; and, for the 16-mic devices at
   0 dB, the oracle-mask SI-SDR under two more realisations of the late reverberation (`rendered_si_sdr`), which
   shows how much of a device's rank is the luck of one realisation.
Rows go to a resumable CSV (`studies/store.py`); `summarise` turns it into tables and plots.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path

import numpy as np

from armear_jax.room.industrial import NOISE_TYPES

from studies.pose_optimisation.summary import TRANSCRIPTS

FIELDS = ["geometry", "snr_db", "device", "masks", "talker_doa", "distance", "face_height", "noise_doa", "noise",
          "reference", "si_sdr_db", "wer", "words", "seconds", "proxy_db", "proxy_sdr_db", "si_sdr_tail_b_db",
          "si_sdr_tail_c_db", "q_deg", "text"]
DEVICES = ("optim", "optim_sdr", "optim_rendered", "paper", "stat_1", "stat_2", "stat_3", "square", "shotgun")
TAIL_SEEDS = (1000, 2000)  # two more late-reverberation realisations per geometry, offsets to its own seed
TAIL_SNR = 0.0  # ... measured at this SNR (the scene the poses were optimised for)
REFINE = dict(starts=3, steps=12, learning_rate=0.02)  # the rendered-objective refinement ...
RENDERED = dict(seconds=1.0, realisations=2)  # ... on 1 s of a training sentence, mean of two tail realisations
GRIDS = {
    "quick": dict(doas=(45.0, 135.0, 225.0, 315.0), distances=(1.5, 2.0), heights=(0.85,),
                  noise_offsets=(90.0, 200.0), snrs=(-5.0, 0.0, 5.0, 10.0), pairs=True),
    "wide": dict(doas=(45.0, 135.0, 225.0, 315.0), distances=(1.0, 1.5, 2.0, 2.5), heights=(0.65, 0.85, 1.05),
                 noise_offsets=(60.0, 130.0, 200.0, 270.0), snrs=(-5.0, 0.0, 5.0, 10.0), pairs=True),
    "full": dict(doas=(45.0, 135.0, 225.0, 315.0), distances=(1.0, 1.5, 2.0, 2.5), heights=(0.65, 0.85, 1.05),
                 noise_offsets=(60.0, 130.0, 200.0, 270.0), snrs=(-5.0, 0.0, 5.0, 10.0), pairs=False),
}
NOISES = NOISE_TYPES  # the paper's six, in one place: armear_jax.room.industrial


@dataclasses.dataclass(frozen=True)
class Geometry:
    index: int
    talker_doa: float
    distance: float
    face_height: float
    noise_doa: float
    noise: str

    @property
    def name(self) -> str:
        return (f"t{self.talker_doa:g}_d{self.distance:g}_h{self.face_height:g}_n{self.noise_doa:g}_{self.noise}")


def geometries(grid: str) -> list[Geometry]:
    """The study's geometries; "quick" and "wide" pair each talker DoA with one noise offset (alternating);
    "wide" and "full" span the issue's distances (1-2.5 m) and three face heights."""
    g = GRIDS[grid]
    out = []
    for i, doa in enumerate(g["doas"]):
        for distance in g["distances"]:
            for height in g["heights"]:
                offsets = (g["noise_offsets"][i % len(g["noise_offsets"])],) if g["pairs"] else g["noise_offsets"]
                for offset in offsets:
                    k = len(out)
                    out.append(Geometry(k, doa, distance, height, (doa + offset) % 360, NOISES[k % len(NOISES)]))
    return out


class Study:
    """Everything built once per run: the arm, the masker, Whisper, the speech."""

    def __init__(self, asr: bool = True, realism=None):
        from armear_jax import arm as A
        from armear_jax import datasets as D
        from armear_jax import pipeline as P
        from armear_jax.room.realism import IDEAL

        self.realism = IDEAL if realism is None else realism  # the simulated hardware, and what the planner knows
        self.model = A.build_arm()
        self.masker = P.dnn_masker()
        self.transcriber = None
        if asr:
            from armear_jax.asr import Transcriber

            self.transcriber = Transcriber()
        self.test = D.embedded_speech("test")

    def speech(self, geometry: Geometry) -> tuple[np.ndarray, str]:
        """Two different sentences of one voice, 0.3 s apart (about 5 s)."""
        voices = sorted({u.voice for u in self.test})
        pool = [u for u in self.test if u.voice == voices[geometry.index % len(voices)]]
        a, b = pool[geometry.index % len(pool)], pool[(geometry.index + 1) % len(pool)]
        return np.concatenate([a.load(), np.zeros(4800, np.float32), b.load()]), f"{a.text} {b.text}"

    def poses(self, geometry: Geometry, world) -> dict[str, np.ndarray]:
        """``{device: q [7]}``: the paper's IK pose, the SINR- and SDR-optimised poses and their rendered
        refinement (all checked)."""
        from armear_jax import arm as A
        from armear_jax import datasets as D
        from armear_jax import pose_optimisation as O

        environment = dataclasses.replace(world.environment, talker=world.face)
        face = np.asarray(world.face)
        look = A.named_pose("face_detection").copy()
        look[0] = -np.arctan2(face[1], face[0])
        paper = A.listening_pose(self.model, face, look, environment)
        if paper.status != "ok":
            raise RuntimeError(f"no paper pose: {paper.reason}")
        scene = O.pose_scene(world.scene, realism=self.realism)
        optimised = {objective: O.optimise_pose(self.model, scene, environment, paper.q[None],
                                                config=O.OptimiseConfig(objective=objective))
                     for objective in O.OBJECTIVES}
        if any(o.q is None for o in optimised.values()):
            raise RuntimeError("no optimised pose passed the safety checks")
        train = D.embedded_speech("train")
        speech = np.concatenate([train[(geometry.index + k) % len(train)].load() for k in range(2)])
        objective = O.rendered_objective(world.scene, O.pose_scene(world.scene, directivity=True,
                                                                   realism=self.realism), speech,
                                         seconds=RENDERED["seconds"], order=world.scene.order,
                                         seed=world.scene.seed + 10_000, realisations=RENDERED["realisations"])
        starts = np.stack([paper.q, optimised["sinr"].q, optimised["sdr"].q])
        refined = O.optimise_pose(self.model, objective, environment, starts,
                                  config=O.OptimiseConfig(objective="rendered", **REFINE))
        if refined.q is None:
            raise RuntimeError("no refined pose passed the safety checks")
        return {"paper": paper.q, "optim": optimised["sinr"].q, "optim_sdr": optimised["sdr"].q,
                "optim_rendered": refined.q}

    def tail_realisations(self, world, mics: dict, speech: np.ndarray, snr: float) -> dict:
        """``{device: (SI-SDR under tail b, under tail c)}``: oracle-mask MVDR at mic 16 (`rendered_si_sdr`, the
        renderer's order and tail) for the 16-mic devices' `mics` ``{name: [16, 3]}`` at `snr`."""
        import jax.numpy as jnp

        from armear_jax import pose_optimisation as O

        scene = dataclasses.replace(world.scene, snr_db=snr)
        pose = O.pose_scene(scene, directivity=True, realism=self.realism)
        stacked = jnp.stack(list(mics.values()))
        values = []
        for offset in TAIL_SEEDS:
            objective = O.rendered_objective(scene, pose, speech, seconds=len(speech) / 16_000, order=scene.order,
                                             seed=scene.seed + offset)
            values.append(np.asarray(_rendered_batch()(stacked, objective)))
        return {name: (float(values[0][k]), float(values[1][k])) for k, name in enumerate(mics)}

    def run_geometry(self, geometry: Geometry, store, snrs, chosen: dict | None = None) -> None:
        """Measure `geometry` at `snrs` into `store`. `chosen` ``{device: q [7]}`` (the poses an earlier run
        recorded, `recorded_poses`) skips the optimisation and the extra tail realisations."""
        import jax.numpy as jnp

        import armear_jax as aj
        from armear_jax import arm as A
        from armear_jax import pipeline as P
        from armear_jax import pose_optimisation as O
        from armear_jax import room as R
        from armear_jax import simulation as S
        from armear_jax.metrics import word_error_rate

        world = S.make_world(geometry.talker_doa, geometry.noise_doa, geometry.noise, 0.0, seed=geometry.index,
                             talker_distance=geometry.distance, face_height=geometry.face_height)
        tails_wanted = chosen is None
        chosen = self.poses(geometry, world) if chosen is None else chosen
        scene = O.pose_scene(world.scene, realism=self.realism)
        arm_poses = {**chosen, **{f"stat_{k}": A.named_pose(f"stat_{k}") for k in (1, 2, 3)}}
        ee = np.asarray(A.forward_kinematics(self.model, jnp.asarray(chosen["paper"], jnp.float32))
                        .end_effector_position)
        square = R.square_array()
        devices = {**{name: R.ArmDevice(tuple(q)) for name, q in arm_poses.items()},
                   "square": square, "shotgun": R.ShotgunMic(tuple(ee), world.face)}
        speech, text = self.speech(geometry)
        ideal = self.realism.ideal and self.realism.talker_level_dba_1m is None
        once = R.render(world.scene, devices, speech, reference="optim") if ideal else None

        def rendered_at(snr: float):  # (rendered, noise scale): under `ideal` one render at 0 dB scaled per SNR;
            if ideal:  # otherwise a render per SNR, so the floors and the converter stay at their levels
                return once, np.float32(10 ** (-snr / 20))
            return R.render(dataclasses.replace(world.scene, snr_db=snr), devices, speech, reference="optim",
                            realism=self.realism), np.float32(1.0)

        square_mics = jnp.asarray(square.positions, jnp.float32)
        mics = {**{name: A.forward_kinematics(self.model, jnp.asarray(q, jnp.float32)).mic_positions
                   for name, q in arm_poses.items()}, "square": square_mics}
        q_deg = {name: " ".join(f"{v:.3f}" for v in np.rad2deg(q)) for name, q in arm_poses.items()}

        def proxies(objective: str, at) -> dict:  # every 16-mic device's proxy for the scene `at`
            scores = O.score_poses(self.model, np.stack(list(arm_poses.values())), at, objective)
            return {**dict(zip(arm_poses, np.asarray(scores))),
                    "square": float(O.proxy_of_positions(square_mics, at, objective))}

        proxy = proxies("sinr", scene)  # at 0 dB; the SINR proxy moves dB for dB with the SNR
        ref = aj.REFERENCE_MIC
        base = dict(geometry=geometry.name, talker_doa=geometry.talker_doa, distance=geometry.distance,
                    face_height=geometry.face_height, noise_doa=geometry.noise_doa, noise=geometry.noise,
                    seconds=len(speech) / aj.SAMPLE_RATE, words=len(text.split()))
        for snr in snrs:
            if all(store.done(geometry.name, snr, d, m) for d in DEVICES for m in ("oracle", "dnn")):
                continue
            rendered, scale = rendered_at(snr)
            proxy_sdr = proxies("sdr", O.pose_scene(dataclasses.replace(world.scene, snr_db=snr), realism=self.realism))
            tails = self.tail_realisations(world, mics, speech, snr) if tails_wanted and snr == TAIL_SNR else {}
            rows, heard = [], []  # heard: (row, clip) pairs to transcribe
            for name, r in rendered.items():
                noise = r.noise * scale
                mixture = r.speech + noise
                if name == "shotgun":
                    si = float(aj.si_sdr(mixture[0], r.speech[0]))
                    pair = [dict(base, snr_db=snr, device=name, masks=m, reference=1, si_sdr_db=si, proxy_db="",
                                 proxy_sdr_db="") for m in ("oracle", "dnn")]
                    rows += pair
                    heard.append((pair, mixture[0]))
                    continue
                recording = P.Recording(mixture, np.zeros(7), r.speech, noise)
                spectrum = aj.stft(jnp.asarray(mixture))
                for masks, masker in (("oracle", P.oracle_masker), ("dnn", self.masker)):
                    m = masker(recording, spectrum)
                    out, _ = P.enhance(spectrum, m, ref, mixture.shape[-1])
                    row = dict(base, snr_db=snr, device=name, masks=masks, reference=ref + 1,
                               si_sdr_db=float(aj.si_sdr(out, r.speech[ref])), proxy_db=float(proxy[name]) + snr,
                               proxy_sdr_db=float(proxy_sdr[name]), q_deg=q_deg.get(name, ""))
                    if masks == "oracle" and tails:
                        row["si_sdr_tail_b_db"], row["si_sdr_tail_c_db"] = tails[name]
                    rows.append(row)
                    if masks == "dnn":
                        heard.append(([row], out))
                        if name == "optim":
                            for extra, clip in self._references(base, snr, spectrum, m, r.speech):
                                rows.append(extra)
                                heard.append(([extra], clip))
            stat = rendered["stat_1"]
            unprocessed = stat.speech[ref] + stat.noise[ref] * scale
            row = dict(base, snr_db=snr, device="input_mic16_stat_1", masks="none", reference=16,
                       si_sdr_db=float(aj.si_sdr(unprocessed, stat.speech[ref])), proxy_db="", proxy_sdr_db="")
            rows.append(row)
            heard.append(([row], unprocessed))
            texts = self._transcribe([clip for _, clip in heard])
            for (owners, _), said in zip(heard, texts, strict=True):
                for owner in owners:
                    owner["text"] = said
                    owner["wer"] = "" if self.transcriber is None else float(word_error_rate(text, said)[1])
            for row in rows:
                for field in FIELDS:
                    row.setdefault(field, "")
                store.add(row)

    def _references(self, base, snr, spectrum, masks, speech) -> list[tuple[dict, np.ndarray]]:
        """Reference-mic strategies on the optimised pose (DNN masks): the estimated-SNR pick and the oracle
        best of all 16 by SI-SDR, each with its output clip."""
        import armear_jax as aj
        from armear_jax import pipeline as P

        outputs = [P.enhance(spectrum, masks, r, speech.shape[-1])[0] for r in range(16)]
        scores = [float(aj.si_sdr(o, speech[r])) for r, o in enumerate(outputs)]
        chosen = P.enhance(spectrum, masks, "auto", speech.shape[-1])[1]
        best = int(np.argmax(scores))
        return [(dict(base, snr_db=snr, device="optim", masks="dnn_ref_estimated", reference=chosen + 1,
                      si_sdr_db=scores[chosen], proxy_db="", proxy_sdr_db=""), outputs[chosen]),
                (dict(base, snr_db=snr, device="optim", masks="dnn_ref_oracle", reference=best + 1,
                      si_sdr_db=scores[best], proxy_db="", proxy_sdr_db=""), outputs[best])]

    def _transcribe(self, clips) -> list[str]:
        if self.transcriber is None:
            return [""] * len(clips)
        return self.transcriber.transcribe_many([np.asarray(c, np.float32) for c in clips])


@functools.cache
def _rendered_batch():
    """`rendered_si_sdr_of_positions` over a batch of mic sets ``[D, C, 3] -> [D]``, jitted once."""
    import jax

    from armear_jax import pose_optimisation as O

    return jax.jit(jax.vmap(O.rendered_si_sdr_of_positions, in_axes=(0, None)))


def recorded_poses(rows: list[dict], geometry: str) -> dict[str, np.ndarray] | None:
    """``{device: q [7]}`` (radians) of the optimised and the paper's poses as the rows of `geometry` recorded them
    (``q_deg``, 1e-3 degree: under 30 um at the end effector), or None where the geometry has no complete record."""
    q = {r["device"]: r["q_deg"] for r in rows if r["geometry"] == geometry and r["q_deg"] != ""}
    if not all(d in q for d in DEVICES[:4]):
        return None
    return {d: np.deg2rad(np.array(q[d].split(), float)) for d in DEVICES[:4]}


def run(grid: str, out: Path, asr: bool = True, limit: int | None = None, start: int = 0,
        realism: str = "lab") -> Path:
    """Run (or resume) geometries ``start .. limit - 1`` of `grid` under the `realism` preset (the simulated
    hardware and what the objectives model), writing ``out/results.csv``; returns its path. Disjoint spans run
    on two machines make CSVs that concatenate."""
    from studies.folders import claim
    from studies.store import ResultStore

    preset = claim(out, realism)
    store = ResultStore(out / "results.csv", FIELDS, key_size=4)
    return _sweep(grid, store, Study(asr, preset), slice(start, limit))


def transcribe(grid: str, out: Path, limit: int | None = None, start: int = 0, realism: str = "lab") -> Path:
    """Whisper WER for a run made without it (``asr=False``, e.g. on the GPU machine, which has no Whisper): each
    geometry of ``out/results.csv`` is rendered and beamformed again at the poses its rows recorded (nothing is
    re-optimised) and transcribed. Whole rows go to ``out/transcripts.csv`` (resumable); `summary.load` takes
    the WER from there and reports how closely the SI-SDR was reproduced. Returns its path."""
    from studies.store import ResultStore

    from studies.folders import claim

    preset = claim(out, realism)
    recorded = ResultStore(out / "results.csv", FIELDS, key_size=4).rows()
    store = ResultStore(out / TRANSCRIPTS, FIELDS, key_size=4)
    return _sweep(grid, store, Study(asr=True, realism=preset), slice(start, limit), recorded)


def _sweep(grid: str, store, study: Study, span: slice, recorded: list[dict] | None = None) -> Path:
    """`study.run_geometry` over the grid's geometries in `span` not yet in `store`, with progress; at the
    optimised poses, or at those the `recorded` rows hold (geometries without them are skipped)."""
    cases = geometries(grid)[span]
    snrs = GRIDS[grid]["snrs"]
    start = time.perf_counter()
    for k, geometry in enumerate(cases):
        if all(store.done(geometry.name, s, d, "dnn") for s in snrs for d in DEVICES):
            print(f"[{k + 1}/{len(cases)}] {geometry.name}: done earlier", flush=True)
            continue
        poses = None if recorded is None else recorded_poses(recorded, geometry.name)
        if recorded is not None and poses is None:
            print(f"[{k + 1}/{len(cases)}] {geometry.name}: skipped (no poses recorded yet)", flush=True)
            continue
        t = time.perf_counter()
        try:
            study.run_geometry(geometry, store, snrs, poses)
        except RuntimeError as error:
            print(f"[{k + 1}/{len(cases)}] {geometry.name}: skipped ({error})", flush=True)
            continue
        elapsed = time.perf_counter() - start
        print(f"[{k + 1}/{len(cases)}] {geometry.name}: {time.perf_counter() - t:.0f} s "
              f"(elapsed {elapsed / 60:.1f} min, ETA {elapsed / (k + 1) * (len(cases) - k - 1) / 60:.1f} min)",
              flush=True)
    return store.path
