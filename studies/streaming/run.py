"""Streaming against offline, and the moving array (issue 27).

Over 350 lines because it holds the study's three parts, each its own resumable loop over its grid.

Three parts, each a resumable CSV in the results folder:

- ``ssl``: the SSL study's quick grid (`studies.ssl.run`: the same images, mixing and recording keys, so its rows
  pair with ``studies/ssl/results/quick-lab``) through `armear_jax.streaming`; per mixture the tracker's azimuth
  at the end of the 3 s and the median of its map azimuths over the frames a talker was active.
- ``enhancement``: the enhancement study's quick grid (`studies.enhancement.pipeline`: the same renders, gains and
  keys) at the listening pose ("optim") and Stat. 1; per mixture the SI-SDR after the first second of the
  streaming output and, on the same span, of the offline mask-based MVDR (`pipeline.enhance`).
- ``moving``: the arm turns from Stat. 1 to the face-detection configuration facing the talker (`look_pose`, the
  paper's turn) while the talker speaks, rendered block-wise (`room.moving.render_moving`); the stream localises
  with the mic positions FK gives each hop, and again with the Stat. 1 positions throughout (an SSL that ignores
  the motion). Per scene the tracker's and the frame maps' azimuths per hop go to ``moving_frames.npz``.

Masks: "oracle" (IRMs of the speech and noise images, frame by frame) and "dnn": the shipped causal masker in the
stream, the shipped `small` BLSTM offline (each the deployable one of its kind).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

HOP, RATE = 128, 16000
SSL_FIELDS = ["speech_doa", "noise_doa", "noise", "snr_db", "masks", "truth_deg", "tracked_deg", "tracked_error_deg",
              "median_deg", "median_error_deg", "offline_causal_deg", "offline_causal_error_deg", "active_frames",
              "starts", "first_start_s", "seconds_run"]
ENH_FIELDS = ["speech_doa", "segment", "noise_doa", "noise", "snr_db", "device", "masks", "stream_si_sdr_db",
              "offline_si_sdr_db", "input_si_sdr_db", "seconds", "seconds_run"]
MOVING_FIELDS = ["speech_doa", "noise_doa", "noise", "snr_db", "masks", "geometry", "truth_deg", "tracked_deg",
                 "tracked_error_deg", "moving_mean_error_deg", "after_mean_error_deg", "move_start_s", "move_end_s",
                 "seconds_run"]
ENH_DEVICES = ("optim", "stat_1")
MOVING_SCENES = ((60.0, 200.0, "drill"), (120.0, 300.0, "compressed_air"), (240.0, 60.0, "mine_noise"),
                 (300.0, 150.0, "drill"))
MOVING = dict(snr_db=5.0, seconds=6.0, start_s=1.0, speed_fraction=0.5, block_seconds=0.1)
SKIP_S = 1.0  # SI-SDR after the first second (the stream's SCMs and weights settle)


def causal_weights() -> Path:
    from importlib import resources

    return Path(str(resources.files("armear_jax") / "data" / "mask_net_causal.msgpack"))


def _error(estimate, truth) -> float:
    from armear_jax.grids import azimuth_error_deg

    return float(azimuth_error_deg(estimate, truth))


class Streamer:
    """Streams of a batch through `streaming.process`, one after another, with oracle masks or the causal masker."""

    def __init__(self, arm, ssl_channels=tuple(range(8))):
        import jax

        from armear_jax import streaming as S
        from armear_jax.mask_net import load_mask_net

        self.S = S
        self.arm = arm
        path = causal_weights()
        masker, variables = load_mask_net(path) if path.is_file() else (None, None)
        self.configs = {"oracle": S.StreamConfig(ssl_channels=ssl_channels)}
        self.params = {"oracle": S.stream_params(arm)}
        if masker is not None:
            self.configs["dnn"] = S.StreamConfig(masker=masker, ssl_channels=ssl_channels)
            self.params["dnn"] = S.stream_params(arm, masker_variables=variables)
        self._batched = {}
        self.jax = jax

    def __call__(self, kind: str, audio: np.ndarray, joints: np.ndarray, speech=None, noise=None):
        """Streams of a batch: audio ``[B, C, N]`` (N whole hops), joints ``[B, H, 7]``; oracle masks need the
        speech and noise images ``[B, C, N]``. Returns the `StreamOutput` with leading ``[B, H]`` (NumPy)."""
        import jax.numpy as jnp

        from armear_jax.masks import ideal_ratio_mask
        from armear_jax.stft import stft

        if kind not in self.configs:
            raise FileNotFoundError(f"DNN streaming needs the causal masker at {causal_weights()}.")
        config, params = self.configs[kind], self.params[kind]
        if kind not in self._batched:
            S = self.S

            def one(params, x, q, m):  # params an argument: the weights are not folded into the program
                return S.process(config, params, S.stream_init(config, x.shape[0]), x, q, m)[1]

            # one stream per call, not vmapped: under vmap the refresh and map conditions become selects that
            # compute both branches every frame
            self._batched[kind] = self.jax.jit(one)
        masks = None
        if kind == "oracle":
            shift = lambda y: jnp.asarray(np.concatenate([np.zeros((*y.shape[:-1], HOP), np.float32), y], -1))
            hops = audio.shape[-1] // HOP
            masks = self.jax.vmap(lambda s, b: ideal_ratio_mask(stft(s), stft(b))[..., :hops])(shift(speech),
                                                                                                 shift(noise))
        outs = [self._batched[kind](params, jnp.asarray(audio[i], jnp.float32), jnp.asarray(joints[i], jnp.float32),
                                    None if masks is None else masks[i]) for i in range(len(audio))]
        return self.jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(x) for x in a]), *outs)


def _whole_hops(x: np.ndarray) -> np.ndarray:
    n = int(np.ceil(x.shape[-1] / HOP)) * HOP
    return np.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, n - x.shape[-1])])


def _active_median(out, k: int) -> float:
    from armear_jax.localisation import median_azimuth

    import jax.numpy as jnp

    active = out.active[k]
    if not active.any():
        return float("nan")
    return float(np.rad2deg(median_azimuth(jnp.deg2rad(jnp.asarray(out.azimuth_deg[k])),
                                           jnp.asarray(active, jnp.float32)))) % 360


class _OfflineCausal:
    """The offline whitened SRP-PHAT (icosphere(4), median over frames, as `studies.ssl`) with the causal masker's
    masks of the whole recording: the DNN rows' offline twin with the stream's own masker."""

    def __init__(self, mics):
        import functools

        import jax

        from armear_jax.mask_net import load_mask_net, predict_masks

        config, self.variables = load_mask_net(causal_weights(), backend="scan")
        self.predict = jax.jit(functools.partial(predict_masks, config))
        self.mics = mics

    def __call__(self, audio: np.ndarray) -> float:
        import jax.numpy as jnp

        import armear_jax as aj
        from armear_jax.pipeline import localise

        spectrum = aj.stft(jnp.asarray(audio[:8], jnp.float32))
        return localise(spectrum, self.predict(self.variables, spectrum), jnp.asarray(self.mics)).azimuth_deg


def ssl_part(out: Path, realism: str = "lab", batch: int = 8, limit: int | None = None,
             masks=("oracle", "dnn")) -> Path:
    """The SSL quick grid streamed; rows pair with the SSL study's quick grid under the same preset."""
    from armear_jax.room.scenes import noise_gain
    from studies.folders import claim
    from studies.ssl.run import Images, cases
    from studies.store import ResultStore

    preset = claim(out, realism)
    store = ResultStore(out / "ssl.csv", SSL_FIELDS, key_size=5)
    images = Images(realism=preset)
    streamer = Streamer(images.model)
    offline_causal = _OfflineCausal(images.mics[:8]) if "dnn" in streamer.configs else None
    rank = {c: i for i, c in enumerate(cases("quick"))}
    kinds = [m for m in masks if m in streamer.configs]
    todo = [(c, m) for c in list(cases("quick"))[:limit] for m in kinds if not store.done(*c, m)]
    print(f"ssl: {len(todo)} streams to run", flush=True)
    start = time.perf_counter()
    for k in range(0, len(todo), batch):
        chunk = todo[k:k + batch]
        for kind in kinds:
            part = [c for c, m in chunk if m == kind]
            if not part:
                continue
            xs, bs = [], []
            for s, d, noise_kind, snr in part:
                x, b = images.speech_image(s), images.noise_image(d, noise_kind)
                x, b = images.record(x, noise_gain(x[:4], b[:4], snr) * b, rank[(s, d, noise_kind, snr)])
                xs.append(_whole_hops(x))
                bs.append(_whole_hops(b))
            x, b = np.stack(xs), np.stack(bs)
            q = np.broadcast_to(np.asarray(images.q, np.float32), (len(part), x.shape[-1] // HOP, 7))
            tick = time.perf_counter()
            result = streamer(kind, x + b, q, x, b)
            each = (time.perf_counter() - tick) / len(part)
            rows = []
            for i, (s, d, noise_kind, snr) in enumerate(part):
                offline = offline_causal(x[i] + b[i]) if kind == "dnn" else None
                starts = np.flatnonzero(result.started[i])
                tracked, median = float(result.tracked_deg[i, -1]), _active_median(result, i)
                rows.append(dict(speech_doa=s, noise_doa=d, noise=noise_kind, snr_db=snr, masks=kind, truth_deg=s % 360,
                                 tracked_deg=tracked, tracked_error_deg=_error(tracked, s),
                                 median_deg=median, median_error_deg=_error(median, s) if np.isfinite(median) else "",
                                 offline_causal_deg="" if offline is None else offline,
                                 offline_causal_error_deg="" if offline is None else _error(offline, s),
                                 active_frames=int(result.active[i].sum()), starts=len(starts),
                                 first_start_s=(starts[0] + 1) * HOP / RATE if len(starts) else "", seconds_run=each))
            store.add_many(rows)
        done = min(k + batch, len(todo))
        elapsed = time.perf_counter() - start
        print(f"ssl [{done}/{len(todo)}] {elapsed / 60:.1f} min, ETA {elapsed / done * (len(todo) - done) / 60:.1f} min",
              flush=True)
    return store.path


def _si_sdr(estimate, reference) -> float:
    import armear_jax as aj

    return float(aj.si_sdr(np.asarray(estimate, np.float32), np.asarray(reference, np.float32)))


def enhancement_part(out: Path, realism: str = "lab", limit: int | None = None, masks=("oracle", "dnn")) -> Path:
    """The enhancement quick grid at the listening pose and Stat. 1: streaming vs offline SI-SDR after 1 s."""
    import jax.numpy as jnp

    import armear_jax as aj
    from armear_jax.pipeline import Recording, dnn_masker, enhance, oracle_masker
    from armear_jax.room import noise_gain
    from armear_jax.streaming import latency_samples
    from studies.enhancement import grid as G
    from studies.enhancement.pipeline import Renderer
    from studies.folders import claim
    from studies.store import ResultStore

    preset = claim(out, realism)
    store = ResultStore(out / "enhancement.csv", ENH_FIELDS, key_size=7)

    class Listening(Renderer):  # only the two devices streamed: the renders of the others are not needed
        def devices(self, speech_doa):
            return {name: device for name, device in super().devices(speech_doa).items() if name in ENH_DEVICES}

    groups = G.groups("quick")[:limit]
    renderer = Listening(segments=tuple(s for g in groups for s in g.segments), realism=preset)
    streamer = Streamer(renderer.model)
    offline_masker = dnn_masker()
    kinds = [m for m in masks if m in streamer.configs]
    lag = latency_samples()
    start = time.perf_counter()
    for number, group in enumerate(groups):
        if all(store.done(group.speech_doa, s, group.noise_doa, group.noise, snr, dev, m) for s in group.segments
               for snr in group.snrs for dev in ENH_DEVICES for m in kinds):
            continue
        noise = renderer.noise_images(group.speech_doa, group.noise_doa, group.noise)
        for segment in group.segments:
            speech = renderer.speech_images(group.speech_doa, segment)
            length = len(renderer.speech[segment][0])
            for snr in group.snrs:
                gain = np.float32(noise_gain(speech["optim"][:4, :length], noise["optim"][:4, :length], snr))
                for device in ENH_DEVICES:
                    index = G.DEVICES.index(device)
                    key = (int(group.speech_doa) * 7919 + int(group.noise_doa) * 104729 + G.NOISES.index(group.noise)
                           * 13 + segment * 1009 + int(snr + 20) * 31 + index) % (2**31)  # as pipeline.mixtures
                    cut = np.concatenate([noise[device][:, :length], np.zeros_like(noise[device][:, length:])], 1)
                    x, b = renderer.record(device, group.speech_doa, speech[device], gain * cut, key)
                    flush = ((0, 0), (0, lag))  # the stream emits each sample `lag` later: run that much longer
                    x, b = _whole_hops(np.pad(x[:, :length], flush)), _whole_hops(np.pad(b[:, :length], flush))
                    q = np.asarray(renderer.devices(group.speech_doa)[device].q, np.float32)
                    joints = np.broadcast_to(q, (1, x.shape[-1] // HOP, 7))
                    ref = aj.REFERENCE_MIC
                    span = slice(int(SKIP_S * RATE), length)
                    spectrum = aj.stft(jnp.asarray(x + b))
                    for kind in kinds:
                        if store.done(group.speech_doa, segment, group.noise_doa, group.noise, snr, device, kind):
                            continue
                        tick = time.perf_counter()
                        result = streamer(kind, (x + b)[None], joints, x[None], b[None])
                        streamed = result.enhanced[0].reshape(-1)[lag:lag + length]
                        recording = Recording(x + b, q, x, b)
                        offline_masks = (oracle_masker if kind == "oracle" else offline_masker)(recording, spectrum)
                        offline, _ = enhance(spectrum, offline_masks, ref, x.shape[-1])
                        store.add(dict(speech_doa=group.speech_doa, segment=segment, noise_doa=group.noise_doa,
                                       noise=group.noise, snr_db=snr, device=device, masks=kind,
                                       stream_si_sdr_db=_si_sdr(streamed[span], x[ref, span]),
                                       offline_si_sdr_db=_si_sdr(offline[span], x[ref, span]),
                                       input_si_sdr_db=_si_sdr((x + b)[ref, span], x[ref, span]),
                                       seconds=length / RATE, seconds_run=time.perf_counter() - tick))
        elapsed = time.perf_counter() - start
        print(f"enhancement [{number + 1}/{len(groups)}] {elapsed / 60:.1f} min", flush=True)
    return store.path


def _moving_scene(speech_doa: float, noise_doa: float, kind: str, preset, cache: Path | None = None):
    """(speech, noise ``[C, N]``, N, hop joints ``[H, 7]``, (move start, end) s) of one moving-arm scene; with
    `cache`, the render is kept there (``.npz``, written atomically) and read back on the next run."""
    import dataclasses
    import hashlib

    tag = json.dumps([speech_doa, noise_doa, kind, MOVING, dataclasses.asdict(preset)], sort_keys=True, default=str)
    path = None if cache is None else Path(cache) / f"moving-{hashlib.sha256(tag.encode()).hexdigest()[:16]}.npz"
    if path is not None and path.exists():
        saved = np.load(path)
        return (saved["speech"], saved["noise"], int(saved["n"]), saved["joints"],
                (float(saved["move"][0]), float(saved["move"][1])))
    result = _render_moving_scene(speech_doa, noise_doa, kind, preset)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, speech=result[0], noise=result[1], n=result[2], joints=result[3], move=np.asarray(result[4]))
        tmp.replace(path)
    return result


def _render_moving_scene(speech_doa: float, noise_doa: float, kind: str, preset):
    from armear_jax.arm.poses import named_pose
    from armear_jax.arm.safety import plan_trajectory
    from armear_jax.room.moving import hop_joints, render_moving
    from armear_jax.simulation import make_world
    from armear_jax.vision.search import look_pose
    from studies.evaluation_data import voice_speech

    world = make_world(speech_doa, noise_doa, kind, MOVING["snr_db"], seed=1)
    q0 = named_pose("stat_1")
    times, waypoints = plan_trajectory(q0, look_pose(np.deg2rad(speech_doa)), MOVING["speed_fraction"])
    voice = int(round(speech_doa / 60.0)) % 3
    speech = voice_speech(voice, MOVING["seconds"])[0]
    rendered = render_moving(world.scene, times, waypoints, speech, start_s=MOVING["start_s"],
                             block_seconds=MOVING["block_seconds"], realism=preset)
    n = rendered.mixture.shape[-1] // HOP * HOP
    joints = hop_joints(times, waypoints, n, start_s=MOVING["start_s"])
    return (rendered.speech[:, :n], rendered.noise[:, :n], n, joints,
            (MOVING["start_s"], MOVING["start_s"] + float(times[-1])))


def moving_part(out: Path, realism: str = "lab", masks=("oracle", "dnn"), cache: Path | None = None) -> Path:
    """The arm turning towards the talker: FK-aware streaming SSL against one that keeps the start geometry."""
    from armear_jax.arm.kinematics import build_arm
    from studies.folders import claim
    from studies.store import ResultStore

    preset = claim(out, realism)
    store = ResultStore(out / "moving.csv", MOVING_FIELDS, key_size=6)
    frames_path = out / "moving_frames.npz"
    frames = dict(np.load(frames_path)) if frames_path.exists() else {}
    streamer = Streamer(build_arm())
    kinds = [m for m in masks if m in streamer.configs]
    for number, (speech_doa, noise_doa, kind) in enumerate(MOVING_SCENES):
        keys = [(speech_doa, noise_doa, kind, MOVING["snr_db"], m, g) for m in kinds for g in ("fk", "static")]
        if all(store.done(*k) for k in keys):
            continue
        tick = time.perf_counter()
        x, b, n, joints, (t0, t1) = _moving_scene(speech_doa, noise_doa, kind, preset, cache)
        print(f"moving [{number + 1}/{len(MOVING_SCENES)}] rendered in {time.perf_counter() - tick:.0f} s", flush=True)
        hops = np.arange(1, n // HOP + 1) * HOP / RATE
        rows = []
        for m in kinds:
            both = np.stack([joints, np.broadcast_to(joints[0], joints.shape)]).astype(np.float32)
            result = streamer(m, np.stack([x + b] * 2), both, np.stack([x] * 2), np.stack([b] * 2))
            for i, geometry in enumerate(("fk", "static")):
                errors = np.array([_error(a, speech_doa) for a in result.tracked_deg[i]])
                moving = (hops >= t0) & (hops <= t1)
                after = hops > t1
                frames[f"{speech_doa:g}_{m}_{geometry}_tracked"] = result.tracked_deg[i]
                frames[f"{speech_doa:g}_{m}_{geometry}_map"] = result.azimuth_deg[i]
                frames[f"{speech_doa:g}_{m}_{geometry}_active"] = result.active[i]
                rows.append(dict(speech_doa=speech_doa, noise_doa=noise_doa, noise=kind, snr_db=MOVING["snr_db"],
                                 masks=m, geometry=geometry, truth_deg=speech_doa,
                                 tracked_deg=float(result.tracked_deg[i, -1]), tracked_error_deg=float(errors[-1]),
                                 moving_mean_error_deg=float(errors[moving].mean()),
                                 after_mean_error_deg=float(errors[after].mean()) if after.any() else "",
                                 move_start_s=t0, move_end_s=t1, seconds_run=time.perf_counter() - tick))
        frames["hop_seconds"] = hops
        tmp = frames_path.with_name(frames_path.name + ".tmp.npz")
        np.savez(tmp, **frames)
        tmp.replace(frames_path)
        store.add_many(rows)  # after the frames: a row on disk always has its traces
    return store.path


def write_masker_record(out: Path) -> None:
    """``masker.json``: the SHA-256 of the causal weights the DNN rows streamed with (or null)."""
    import hashlib

    path = causal_weights()
    record = {"causal_sha256": hashlib.sha256(path.read_bytes()).hexdigest()[:12] if path.is_file() else None}
    Path(out).mkdir(parents=True, exist_ok=True)
    target = Path(out) / "masker.json"
    tmp = target.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=2))
    tmp.replace(target)
