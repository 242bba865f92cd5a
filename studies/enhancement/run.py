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
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from armear_jax.room.industrial import NOISE_TYPES

KEY = ["speech_doa", "segment", "noise_doa", "noise", "snr_db", "device", "masks"]
FIELDS = KEY + ["reference", "si_sdr_db", "si_sdr_filtered_db", "input_si_sdr_db", "wer", "words", "seconds",
                "text"]
ARRAYS = ("optim", "stat_1", "stat_2", "stat_3", "stat_4")
DEVICES = ARRAYS + ("shotgun",)
NOISES = NOISE_TYPES  # the paper's six, in one place: armear_jax.room.industrial
SPEECH_DOAS = (45.0, 135.0, 225.0, 315.0)
NOISE_DOAS = tuple(float(d) for d in range(10, 360, 20))
SNRS = (-5.0, 0.0, 5.0, 10.0)
SPEECH_DISTANCE, NOISE_DISTANCE, FACE_HEIGHT, NOISE_HEIGHT = 1.5, 2.0, 0.85, 0.25


@dataclasses.dataclass(frozen=True)
class Group:
    """The mixtures that share one speech DoA, noise DoA and noise type (all segments and SNRs)."""

    speech_doa: float
    noise_doa: float
    noise: str
    segments: tuple[int, ...]
    snrs: tuple[float, ...]


# The quick grid: every speech DoA and every noise type once, noise 85-195 deg from the speech (6 groups).
QUICK = ((45.0, 230.0, "drill"), (135.0, 230.0, "engine"), (135.0, 330.0, "electric_noise"),
         (225.0, 310.0, "compressed_air"), (225.0, 50.0, "mine_noise"), (315.0, 50.0, "vacuum_pump"))


def _wer_groups() -> list[Group]:
    """The WER grid: each speech DoA x each noise type once (24 groups, 4 per noise type: the stratum of its
    intervals), each with its own segment (16..39, apart from the paper grid's 0..15) and a noise DoA that walks
    the paper's 18 (steps of 7, so the 24 cover them all); ordered speech DoA first, so every prefix of 6k
    groups holds each noise type k times."""
    out = []
    for i, speech_doa in enumerate(SPEECH_DOAS):
        for j, noise in enumerate(NOISES):
            k = i * len(NOISES) + j
            out.append(Group(speech_doa, NOISE_DOAS[(7 * k) % len(NOISE_DOAS)], noise, (16 + k,), SNRS))
    return out


def groups(grid: str) -> list[Group]:
    """"paper": 4 speech DoAs x 18 noise DoAs x 6 types, 4 segments and 4 SNRs each (6,912 mixtures; speech
    DoA i speaks segments 4i..4i+3); "quick": the six `QUICK` groups, each its own segment (so a table cell
    holds six segments, about 450 words), 4 SNRs (24 mixtures); "wer": the stratified WER grid of
    `_wer_groups` (96 mixtures; about 1,800 words per cell)."""
    if grid == "paper":
        return [Group(s, d, k, tuple(range(4 * i, 4 * i + 4)), SNRS) for i, s in enumerate(SPEECH_DOAS)
                for d in NOISE_DOAS for k in NOISES]
    if grid == "quick":
        return [Group(s, d, k, (i,), SNRS) for i, (s, d, k) in enumerate(QUICK)]
    if grid == "wer":
        return _wer_groups()
    raise ValueError(f"`grid` must be one of {GRIDS}; got {grid!r}.")


GRIDS = ("quick", "paper", "wer")


def segment_speech(segment: int) -> tuple[np.ndarray, str]:
    """Speech segment `segment`: about 70 words (25 s) of one held-out test voice, and its text
    (`studies.evaluation_data.segment`)."""
    from studies.evaluation_data import segment as test_segment

    return test_segment(segment)


class Renderer:
    """The devices for each speech DoA and the image of every source at every device, ``[C, N]`` each."""

    def __init__(self, segments=(0, 1, 2, 3), realism=None):
        from armear_jax import arm as A
        from armear_jax import room as R

        self.A, self.R = A, R
        self.realism = R.IDEAL if realism is None else realism
        self.model = A.build_arm()
        self.speech = {k: segment_speech(k) for k in segments}
        self.dry = {k: R.dry_speech(signal, self.realism) for k, (signal, _) in self.speech.items()}
        self.n = max(len(s) for s, _ in self.speech.values())
        self.rir_length = int(np.ceil((0.05 + 0.4) * 16000))
        self.room = R.Scene(R.Talker((1.0, 0.0, 0.0)), ()).room()
        self._devices: dict[float, dict] = {}
        self._speech_images: dict[tuple, np.ndarray] = {}
        self._ego: dict[tuple, np.ndarray] = {}

    def face(self, speech_doa: float) -> np.ndarray:
        return np.asarray(self.R.position_from_doa(speech_doa, SPEECH_DISTANCE, FACE_HEIGHT), float)

    def devices(self, speech_doa: float) -> dict:
        """``{name: device}`` for a talker at `speech_doa`; raises RuntimeError when no safe listening pose exists."""
        if speech_doa not in self._devices:
            import jax.numpy as jnp

            from armear_jax.simulation import make_world
            from armear_jax.vision.search import look_pose

            A, R = self.A, self.R
            face = self.face(speech_doa)
            world = make_world(speech_doa, speech_doa + 180.0, NOISES[0], 0.0)
            environment = dataclasses.replace(world.environment, talker=tuple(face))
            plan = A.listening_pose(self.model, face, look_pose(float(np.arctan2(face[1], face[0]))), environment)
            if plan.status != "ok":
                raise RuntimeError(f"no listening pose for a talker at {speech_doa:g} deg: {plan.reason}")
            tool = A.forward_kinematics(self.model, jnp.asarray(plan.q, jnp.float32)).end_effector_position
            self._devices[speech_doa] = {
                "optim": R.ArmDevice(tuple(map(float, plan.q))),
                **{f"stat_{k}": R.ArmDevice(tuple(map(float, A.named_pose(f"stat_{k}")))) for k in (1, 2, 3)},
                "stat_4": R.square_array(),
                "shotgun": R.ShotgunMic(tuple(map(float, np.asarray(tool))), tuple(face)),
            }
        return self._devices[speech_doa]

    def _image(self, device, position, signal, axis, key: int) -> np.ndarray:
        import jax
        import jax.numpy as jnp

        mics, patterns = self.R.device_geometry(device, realism=self.realism)  # as built: true mics, links
        image = self.R.render_images(self.room, jnp.asarray(position, jnp.float32), mics,
                                     jnp.asarray(signal, jnp.float32), jax.random.PRNGKey(key), self.rir_length,
                                     6, True, source_pattern=self.R.LOUDSPEAKER,
                                     source_axis=jnp.asarray(axis, jnp.float32), **patterns)
        return np.asarray(image)

    def speech_images(self, speech_doa: float, segment: int) -> dict[str, np.ndarray]:
        """The talker's image at every device, zero-padded to the longest segment: ``{name: [C, N]}``."""
        key = (speech_doa, segment)
        if key not in self._speech_images:
            if len(self._speech_images) >= len(self.speech):
                self._speech_images.clear()  # one speech DoA (its segments) at a time
            position = self.face(speech_doa)
            padded = np.zeros(self.n, np.float32)
            padded[: len(self.dry[segment])] = self.dry[segment]
            axis = self.R.Talker(tuple(position)).facing()  # toward the base
            self._speech_images[key] = {name: self._image(device, position, padded, axis, 1 + int(speech_doa))
                                        for name, device in self.devices(speech_doa).items()}
        return self._speech_images[key]

    def noise_images(self, speech_doa: float, noise_doa: float, noise: str) -> dict[str, np.ndarray]:
        """The noise loudspeaker's image at every device (one noise segment per type): ``{name: [C, N]}``."""
        position = np.asarray(self.R.position_from_doa(noise_doa, NOISE_DISTANCE, NOISE_HEIGHT), float)
        signal = self.R.dry_noise(self.R.evaluation_noise(noise, self.n, 0), self.realism)
        axis = self.R.NoiseSource(noise, tuple(position)).facing()
        return {name: self._image(device, position, signal, axis, 1000 + int(noise_doa) * 7 + NOISES.index(noise))
                for name, device in self.devices(speech_doa).items()}

    def record(self, device: str, speech_doa: float, speech: np.ndarray, noise: np.ndarray, key: int):
        """What `device` records of one mixture's images (`room.record`: floors, mic errors, converter), with the
        arm's own noise at the arm's devices when the realism has it (one realisation per pose)."""
        import jax

        chosen = self.devices(speech_doa)[device]
        if self.realism.ego_noise and isinstance(chosen, self.R.ArmDevice):
            ego_key = ("ego", chosen.q)
            if ego_key not in self._ego:
                self._ego[ego_key] = self.R.ego_noise_image(self.room, chosen, self.realism, jax.random.PRNGKey(7),
                                                            self.n, self.rir_length)
            noise = noise + self._ego[ego_key][:, : noise.shape[-1]]
        return self.R.record(chosen, speech, noise, jax.random.PRNGKey(key), self.realism)


class Enhancer:
    """Batched mask-based MVDR of 16-mic mixtures from their speech and noise images ``[B, C, N]``.

    Per mask kind ("oracle", "dnn") it returns, for the references R' (every mic, or only mic 16):
    the outputs ``[B, R', N]``, their SI-SDR against the speech image at the reference (docs/conventions.md) and
    their SI-SDR against the beamformed speech image ``w^H X`` (residual noise and artefacts only: the
    filter's own distortion of the reverberant speech is not counted), each ``[B, R']``, and the reference
    the estimated output SNR picks (`select_reference`, 0-based) ``[B]``.
    """

    def __init__(self, weights=None, beamformer: str = "mvdr"):
        import jax

        import armear_jax as aj
        from armear_jax import mask_net

        every_reference_weights = aj.BEAMFORMERS[beamformer]

        config, variables = mask_net.load_mask_net(weights, backend="scan")  # as studies.ssl.run.SCAN_ONLY says

        def one(speech, noise, every_reference: bool):
            n = speech.shape[-1]
            spectrum, speech_spectrum = aj.stft(speech + noise), aj.stft(speech)
            masks = {"oracle": aj.ideal_ratio_mask(speech_spectrum, aj.stft(noise)),
                     "dnn": mask_net.predict_masks(config, variables, spectrum)}
            picked = slice(None) if every_reference else slice(aj.REFERENCE_MIC, aj.REFERENCE_MIC + 1)
            out = {}
            for name, m in masks.items():
                phi_xx, phi_bb = aj.masked_scms(spectrum, m)
                weights = every_reference_weights(phi_xx, phi_bb, aj.LOADING)[picked]  # [R', F, C]
                apply = jax.vmap(aj.apply_weights, (0, None))
                signals = aj.istft(apply(weights, spectrum), n)  # [R', N]
                filtered = aj.istft(apply(weights, speech_spectrum), n)
                out[name] = (signals, jax.vmap(aj.si_sdr)(signals, speech[picked]),
                             jax.vmap(aj.si_sdr)(signals, filtered), aj.select_reference(phi_xx, phi_bb))
            return out

        self._batch = jax.jit(jax.vmap(one, in_axes=(0, 0, None)), static_argnums=2)

    def __call__(self, speech: np.ndarray, noise: np.ndarray, every_reference: bool = False) -> dict:
        """``{masks: (signals [B, R', N], si_sdr [B, R'], si_sdr_filtered [B, R'], pick [B])}`` (NumPy)."""
        import jax.numpy as jnp

        out = self._batch(jnp.asarray(speech), jnp.asarray(noise), every_reference)
        return {name: tuple(np.asarray(a) for a in arrays) for name, arrays in out.items()}


@dataclasses.dataclass
class Mixture:
    """One case of a group at one device: speech and (scaled) noise ``[C, N]``, the true length, the text."""

    segment: int
    snr_db: float
    device: str
    speech: np.ndarray
    noise: np.ndarray
    length: int
    text: str


def mixtures(renderer: Renderer, group: Group, segments, snrs) -> list[Mixture]:
    """Every (segment, SNR, device) mixture of `group`, mixed with the paper's rule; speech and noise are zero
    beyond the segment's length, so padding changes no SCM and no SI-SDR."""
    from armear_jax.room import noise_gain

    noise = renderer.noise_images(group.speech_doa, group.noise_doa, group.noise)
    out = []
    for segment in segments:
        speech = renderer.speech_images(group.speech_doa, segment)
        signal, text = renderer.speech[segment]
        length = len(signal)
        cut = {name: np.concatenate([b[:, :length], np.zeros_like(b[:, length:])], axis=1) for name, b in noise.items()}
        for snr in snrs:
            gain = np.float32(noise_gain(speech["optim"][:4, :length], noise["optim"][:4, :length], snr))
            for index, device in enumerate(DEVICES):
                key = (int(group.speech_doa) * 7919 + int(group.noise_doa) * 104729 + NOISES.index(group.noise) * 13
                       + segment * 1009 + int(snr + 20) * 31 + index) % (2**31)
                x, b = renderer.record(device, group.speech_doa, speech[device], gain * cut[device], key)
                b = np.concatenate([b[:, :length], np.zeros_like(b[:, length:])], axis=1)  # floors end with the clip
                x = np.concatenate([x[:, :length], np.zeros_like(x[:, length:])], axis=1)
                out.append(Mixture(segment, snr, device, x, b, length, text))
    return out


def _si_sdr(estimate: np.ndarray, reference: np.ndarray) -> float:
    import armear_jax as aj

    return float(aj.si_sdr(np.asarray(estimate, np.float32), np.asarray(reference, np.float32)))


class Study:
    """The renders, the enhancer and (optionally) Whisper, built once per run."""

    def __init__(self, asr: bool, segments=(0, 1, 2, 3), batch: int = 20, realism=None, beamformer: str = "mvdr"):
        self.renderer = Renderer(segments, realism)
        self.enhancer = Enhancer(beamformer=beamformer)
        self.batch = batch
        self.transcriber = None
        if asr:
            from armear_jax.asr import Transcriber

            self.transcriber = Transcriber()

    def transcribe(self, clips) -> list[str]:
        if self.transcriber is None or not clips:
            return [""] * len(clips)
        return self.transcriber.transcribe_many([np.asarray(c, np.float32) for c in clips])

    def enhance(self, cases: list[Mixture], every_reference: bool) -> list[dict]:
        """MVDR of every array mixture in `cases`, in batches: ``[{masks: (signals, si_sdr, si_sdr_filtered, pick)}]``
        per mixture (see `Enhancer`); the signals are zero-padded beyond each mixture's `length`."""
        results = []
        for k in range(0, len(cases), self.batch):
            chunk = cases[k:k + self.batch]
            pad = self.batch - len(chunk)  # one compiled shape: pad the last batch with repeats
            speech = np.stack([m.speech for m in chunk] + [chunk[-1].speech] * pad)
            noise = np.stack([m.noise for m in chunk] + [chunk[-1].noise] * pad)
            out = self.enhancer(speech, noise, every_reference)
            results += [{name: tuple(a[i] for a in arrays) for name, arrays in out.items()} for i in range(len(chunk))]
        return results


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
    return _finish(study, store, rows, clips)


def _finish(study: Study, store, rows: list[dict], clips: list[tuple[np.ndarray, str]]) -> int:
    """Transcribe each row's clip (row i owns clip i), score the WER against its text and store the rows."""
    texts = study.transcribe([clip for clip, _ in clips])
    for row, said, (_, text) in zip(rows, texts, clips, strict=True):
        row["text"] = said
        row["wer"] = _word_error(text, said) if study.transcriber is not None else ""
    store.add_many(rows)
    return len(rows)


def _asr_available(asr: bool) -> bool:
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
    from studies._realism import claim, claim_methods
    from studies._store import ResultStore

    preset = claim(out, realism)
    claim_methods(out, {"beamformer": beamformer}, {"beamformer": "mvdr"})
    store = ResultStore(out / "results.csv", FIELDS, key_size=len(KEY))
    every = groups(grid)
    todo = every[:limit]
    if snrs is not None:
        todo = [dataclasses.replace(g, snrs=tuple(s for s in g.snrs if s in snrs)) for g in todo]
    # the renders are padded to the grid's longest segment and the noise is drawn at that length, so the renderer
    # takes the whole grid's segments: a row is the same whatever --limit a run (or a resumed run) had
    study = Study(_asr_available(asr), segments=sorted({s for g in every for s in g.segments}), batch=batch,
                  realism=preset, beamformer=beamformer)
    run_groups(todo, lambda g: group_done(store, g, g.snrs), lambda g: run_group(study, g, store, g.snrs))
    return store.path
