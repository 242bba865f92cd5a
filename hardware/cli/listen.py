"""`armear listen`: the streaming chain (`armear_jax.streaming`) on a 16-channel WAV or live from the 16SoundsUSB.

``armear listen IN.wav --pose POSE --out DIR`` (or ``--trajectory TRAJ.json`` for an arm that moves while it
listens), or ``armear listen --device 16SoundsUSB --pose POSE --out DIR`` (until ``--seconds`` or Ctrl-C).
Hop by hop (8 ms): causal masks, online SCMs and the localiser's map at this hop's geometry, the talker tracker,
the recursive beamformer; `--chunk-hops` hops per compiled call. Writes into DIR:

* ``enhanced.wav``: the enhanced signal (float, 16 kHz), aligned with the input: the stream's latency
  (`streaming.latency_samples`, 24 ms) removed at the start and drained with silence at the end, so it has the
  input's length;
* ``frames.jsonl``: one JSON line per hop (``ceil(N / 128)``), `time_s` the end of the hop;
* ``summary.json``: input, pose or trajectory, settings, talker starts and stops, the final tracked azimuth, the
  measured real-time factor (processing seconds per audio second, compilation apart), the latency, the code.

Live, frames.jsonl grows chunk by chunk (a kill loses at most one) and Ctrl-C stops cleanly: the WAV and the
summary are still written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
from importlib import resources
from pathlib import Path

import numpy as np

from armear_jax.beamforming import BEAMFORMERS
from armear_jax.cli.arguments import POSE_HELP
from armear_jax.streaming import STREAM_LOCALISERS

PROG = "armear listen"
DEFAULT_WEIGHTS = Path(str(resources.files("armear_jax") / "data" / "mask_net_causal.msgpack"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", nargs="?", type=Path, default=None, metavar="FILE.wav",
                        help="a 16-channel WAV at 16 kHz (or give --device)")
    parser.add_argument("--device", default=None, metavar="NAME_OR_INDEX",
                        help="listen live: the capture device's name substring (e.g. 16SoundsUSB) or PortAudio index")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--pose", help=POSE_HELP)
    where.add_argument("--trajectory", type=Path, metavar="TRAJ.json",
                       help='the arm moving: JSON {"times_s": [K, from 0], "q_deg": [K x 7 degrees], "start_s": '
                            "seconds into the recording (optional)}, joints interpolated to the end of each hop")
    parser.add_argument("--out", type=Path, default=Path("armear_out/listen"), help="output folder")
    parser.add_argument("--seconds", type=float, default=None,
                        help="stop after this much audio (default: the whole file; live: until Ctrl-C)")
    parser.add_argument("--weights", type=Path, default=None,
                        help="causal mask network weights (default: the shipped "
                             "armear_jax/data/mask_net_causal.msgpack)")
    parser.add_argument("--beamformer", choices=tuple(BEAMFORMERS), default="mvdr", help="(default mvdr)")
    parser.add_argument("--localiser", choices=tuple(STREAM_LOCALISERS), default="whitened-srp-phat",
                        help="(default whitened-srp-phat)")
    parser.add_argument("--chunk-hops", type=int, default=8, help="hops per compiled call (default 8 = 64 ms)")
    parser.add_argument("--quiet", action="store_true", help="no live view on stderr")
    live = parser.add_argument_group("live capture (with --device)")
    live.add_argument("--samplerate", type=int, default=48000, choices=(16000, 48000), help="device rate (Hz)")
    live.add_argument("--dtype", default="int32", choices=("int32", "float32"), help="32-bit frame format")
    live.add_argument("--channel-map", default=None,
                      help="16 comma-separated mic indices (0-based) of device channels 0..15, or a JSON file")


def _check(args) -> None:
    if (args.input is None) == (args.device is None):
        raise ValueError("give exactly one source: FILE.wav or --device NAME_OR_INDEX.")
    if args.seconds is not None and not args.seconds > 0:
        raise ValueError(f"--seconds must be > 0; got {args.seconds:g}.")
    if args.chunk_hops < 1:
        raise ValueError(f"--chunk-hops must be >= 1; got {args.chunk_hops}.")


def _joints(args):
    from armear_jax.arm.poses import pose_json
    from hardware.cli import resolve_pose
    from hardware.listen_io import JointStream, load_trajectory

    if args.pose is not None:
        q = resolve_pose(args.pose)
        return JointStream(q=q), {"pose": {**pose_json(q), "given": args.pose}, "trajectory": None}
    tr = load_trajectory(args.trajectory)
    entry = {"file": tr["file"], "times_s": tr["times_s"].tolist(),
             "q_deg": np.rad2deg(tr["q_rad"]).round(6).tolist(), "start_s": tr["start_s"]}
    return JointStream(trajectory=tr), {"pose": None, "trajectory": entry}


def _settings(config, args, weights: Path) -> dict:
    """The stream's settings: every `StreamConfig` field (channels 1-based as mics), the masker's, the chunking."""
    plain = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)
             if f.name not in ("masker", "tracker", "stft", "ssl_channels", "reference")}
    return {**plain, "chunk_hops": args.chunk_hops,
            "chunk_ms": 1000.0 * args.chunk_hops * config.stft.hop / config.sample_rate,
            "weights": str(weights), "masker": dataclasses.asdict(config.masker),
            "ssl_mics": [c + 1 for c in config.ssl_channels], "reference_mic": config.reference + 1,
            "tracker": dataclasses.asdict(config.tracker), "n_fft": config.stft.n_fft, "hop": config.stft.hop}


class _View:
    def __init__(self, quiet: bool):
        self.on = not quiet and sys.stderr.isatty()

    def show(self, record: dict | None) -> None:
        from hardware.listen_stream import azimuth_line

        if self.on and record is not None:
            line = azimuth_line(record["time_s"], record["tracked_deg"], record["active"], record["input_db"])
            print("\r" + line, end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.on:
            print(file=sys.stderr, flush=True)


def _stream(streamer, read, limit, frames, view, stop, at_limit: str = "--seconds") -> tuple[str, Exception | None]:
    """Chunk after chunk from ``read(first, count, stop)`` until `limit` samples (the reason then: `at_limit`), a
    stop or an error; returns (what stopped it, the error or None)."""
    error = None

    def wanted(first: int, most: int) -> int:
        return most if limit is None else min(most, limit - first)

    while True:
        try:
            audio = read(streamer.samples, wanted(streamer.samples, streamer.chunk_samples), stop)
            if stop.requested:  # all that has come up to the stop (within the limit), then finish
                first = streamer.samples + audio.shape[1]
                audio = np.concatenate([audio, read(first, wanted(first, sys.maxsize), stop)], axis=1)
        except (TimeoutError, ValueError) as failure:  # the device stopped, or the stream fell behind its buffer
            audio, error = None, failure
        if audio is not None and audio.shape[1] == streamer.chunk_samples and not stop.requested:
            frames.write(streamer.feed(audio))
            view.show(streamer.last)
            continue
        frames.write(streamer.finish(audio))
        view.show(streamer.last)
        if error is not None:
            return f"error: {error}", error
        if stop.requested:
            return ("Ctrl-C" if stop.signum == signal.SIGINT else signal.Signals(stop.signum).name), None
        return at_limit, None


def _live_source(args):
    from hardware.cli import parse_channel_map
    from hardware.recorder import Recorder, RecorderConfig

    device = int(args.device) if str(args.device).isdigit() else args.device
    config = RecorderConfig(device=device, samplerate=args.samplerate, dtype=args.dtype,
                            channel_map=parse_channel_map(args.channel_map), on_overrun="count")
    recorder = Recorder(config)
    index, name = recorder.device  # ValueError listing the devices found
    return recorder, {"kind": "device", "device": name, "index": index, "device_samplerate": args.samplerate,
                      "dtype": args.dtype, "channel_map": list(recorder.channel_map)}


def _inputs(args):
    """(joint stream, pose/trajectory entries, audio or None, recorder or None, input entry, masker, variables,
    weights path); ValueError or ImportError naming what is wrong."""
    from hardware.listen_io import load_causal_masker, read_input

    _check(args)
    joints, where = _joints(args)
    audio = recorder = None
    if args.input is not None:
        audio = read_input(args.input)
        source = {"kind": "file", "path": str(args.input), "channels": int(audio.shape[0]), "sample_rate": 16000}
    else:
        recorder, source = _live_source(args)
    weights = DEFAULT_WEIGHTS if args.weights is None else args.weights
    masker, variables = load_causal_masker(weights, default=args.weights is None)
    return joints, where, audio, recorder, source, masker, variables, weights


def _listen(args, streamer, audio, recorder, source, frames, view, stop):
    """(what stopped the stream, the error or None) after streaming the file or the device into `frames`."""
    from hardware.listen_io import RATE, LiveCapture

    limit = None if args.seconds is None else int(round(args.seconds * RATE))
    if audio is not None:
        at_limit = "--seconds" if limit is not None and limit < audio.shape[1] else "end of input"
        limit = audio.shape[1] if limit is None else min(limit, audio.shape[1])
        return _stream(streamer, lambda first, count, _: audio[:, first:first + count], limit, frames, view, stop,
                       at_limit)
    recorder.start()
    try:
        return _stream(streamer, LiveCapture(recorder).read, limit, frames, view, stop)
    finally:
        recorder.stop()
        source["overruns"] = recorder.overruns


def _summary(streamer, config, args, where, source, weights, stopped) -> dict:
    from armear_jax import __version__
    from armear_jax import streaming as S
    from armear_jax.cli.session_output import source_commit

    seconds, latency, last = streamer.samples / streamer.rate, S.latency_samples(config), streamer.last or {}
    return {
        "source": {"version": __version__, "commit": source_commit()},
        "input": source, **where,
        "config": _settings(config, args, weights),
        "frames": -(-streamer.samples // config.stft.hop), "audio_seconds": seconds,
        "stopped_by": stopped,
        "talker_starts": int(streamer.starts), "talker_stops": int(streamer.stops),
        "active_at_end": bool(last.get("active", False)), "final_tracked_deg": last.get("tracked_deg"),
        "real_time_factor": round(streamer.process_s / seconds, 4) if seconds else None,
        "processing_seconds": round(streamer.process_s, 3), "compile_seconds": round(streamer.compile_s, 2),
        "latency_ms": 1000.0 * latency / streamer.rate, "latency_samples": latency,
        "enhanced": "aligned with the input: the latency removed at the start, drained at the end",
        "files": {"enhanced": "enhanced.wav", "frames": "frames.jsonl"},
    }


def run(args: argparse.Namespace) -> int:
    try:
        joints, where, audio, recorder, source, masker, variables, weights = _inputs(args)
    except (ValueError, ImportError) as error:
        print(f"{PROG}: {error}")
        return 2

    from armear_jax import streaming as S
    from armear_jax._blocks import write_atomic
    from armear_jax.arm.kinematics import build_arm
    from hardware.listen_io import RATE, FramesWriter, StopRequest, write_wav
    from hardware.listen_stream import Streamer

    config = S.StreamConfig(masker=masker, localiser=args.localiser, beamformer=args.beamformer)
    streamer = Streamer(config, S.stream_params(build_arm(), masker_variables=variables), joints, args.chunk_hops)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    what = source.get("path") or f"device {source['device']!r} at {source['device_samplerate']} Hz"
    print(f"{PROG}: {what}; {'pose ' + args.pose if args.pose else 'trajectory ' + str(args.trajectory)}; "
          f"{args.beamformer}, {args.localiser}; {args.chunk_hops} hops a call; latency "
          f"{1000 * S.latency_samples(config) / RATE:g} ms", flush=True)
    streamer.warm_up()  # compile before the first chunk (live: before the stream opens)
    view, frames = _View(args.quiet), FramesWriter(out / "frames.jsonl", live=audio is None)
    try:
        with StopRequest() as stop:
            stopped, error = _listen(args, streamer, audio, recorder, source, frames, view, stop)
    except (ValueError, ImportError) as failure:  # the device refused the stream's settings
        print(f"{PROG}: {failure}")
        return 1
    except KeyboardInterrupt:  # a second Ctrl-C: no draining, no WAV
        view.close()
        print(f"{PROG}: interrupted twice; {out / 'frames.jsonl'} holds the frames so far, nothing else written")
        return 130
    finally:
        frames.close()
    view.close()
    enhanced = streamer.enhanced()
    write_wav(out / "enhanced.wav", enhanced, RATE)
    summary = _summary(streamer, config, args, where, source, weights, stopped)
    write_atomic(out / "summary.json", json.dumps(summary, indent=2, default=_jsonable) + "\n")
    rtf, final = summary["real_time_factor"], summary["final_tracked_deg"]
    print(f"processed {summary['audio_seconds']:.2f} s in {streamer.process_s:.2f} s: real-time factor "
          f"{'-' if rtf is None else format(rtf, '.3f')} (compilation {streamer.compile_s:.1f} s apart); talker "
          f"starts {streamer.starts}, stops {streamer.stops}; final tracked azimuth "
          f"{'-' if final is None else format(final, '.1f')} deg; stopped by {stopped}")
    if source.get("overruns"):
        print(f"{PROG}: {source['overruns']} input overrun(s): frames were dropped by the device")
    print(f"wrote {out / 'enhanced.wav'} ({enhanced.size / RATE:.2f} s), {out / 'frames.jsonl'}, "
          f"{out / 'summary.json'}")
    if error is not None:
        print(f"{PROG}: stopped early: {error}")
        return 1
    return 0 if stop.signum in (None, signal.SIGINT) else 128 + stop.signum


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")
