"""The enhancement study's mixtures, from renders to enhanced signals; `studies.min_wer` and `studies.overall` reuse
them.

`Renderer` renders the image of every source at every device (`segment_speech` the speech), `mixtures` mixes
them per case with the paper's rule (the noise gain from sub-array A of Optim., the same for every device) and
records them at each device, `Enhancer` runs the batched mask-based MVDR with oracle and DNN masks, and `Study`
builds the renders, the enhancer and (optionally) Whisper once per run.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from studies.enhancement.grid import (
    DEVICES,
    FACE_HEIGHT,
    NOISE_DISTANCE,
    NOISE_HEIGHT,
    NOISES,
    SPEECH_DISTANCE,
    Group,
)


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
