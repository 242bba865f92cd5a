"""`armear calibrate`: play a log chirp, record the 16 mics, write per-channel gain (dB rel. the
median) and delay (samples at 16 kHz, GCC-PHAT against the played chirp) as JSON."""

from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path

import numpy as np

from hardware.cli import add_recorder_arguments, recorder_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("armear_out/calibration.json"), help="the calibration JSON")
    parser.add_argument("--chirp-seconds", type=float, default=2.0)
    parser.add_argument("--f0", type=float, default=100.0, help="chirp start (Hz)")
    parser.add_argument("--f1", type=float, default=7000.0, help="chirp end (Hz, < 8000)")
    parser.add_argument("--level", type=float, default=0.2, help="chirp peak (full scale 1; start low)")
    parser.add_argument("--tail", type=float, default=0.5, help="recording after the chirp ends (s)")
    parser.add_argument("--output-device", default="16SoundsUSB", help="playback device name substring")
    parser.add_argument("--output-channel", type=int, default=1, help="1-based output channel of the loudspeaker")
    parser.add_argument("--wav", type=Path, default=None, help="also write the raw 16-channel take here")
    add_recorder_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from hardware.calibration import estimate_gain_delay, log_chirp
    from hardware.recorder import TARGET_RATE, OverrunError, Recorder, find_device, write_recording

    if not 0 < args.level <= 1 or not args.f1 < TARGET_RATE / 2:
        print(f"armear calibrate: need 0 < --level <= 1 and --f1 < {TARGET_RATE // 2} Hz.")
        return 2
    try:
        recorder = Recorder(recorder_config(args))
        sd = recorder.sd
        out_index, out_name = find_device(sd, args.output_device, args.output_channel, kind="output")
        played = log_chirp(args.chirp_seconds, args.f0, args.f1, args.samplerate, args.level)
        with recorder:
            mark = recorder.frames_written
            sd.play(played[:, None], samplerate=args.samplerate, device=out_index, mapping=[args.output_channel],
                    blocking=True)
            # the chirp and the tail from the mark, waiting until the stream has delivered them: counting the
            # frames written by the time play() returns raced the capture thread under load
            audio = recorder.take(mark, len(played) / args.samplerate + args.tail)
    except (ValueError, ImportError, OverrunError, TimeoutError) as error:
        print(f"armear calibrate: {error}")
        return 1
    reference = log_chirp(args.chirp_seconds, args.f0, args.f1, TARGET_RATE, args.level)
    if audio.shape[1] < len(reference):
        print(f"armear calibrate: recorded {audio.shape[1]} samples, shorter than the chirp ({len(reference)}).")
        return 1
    result = estimate_gain_delay(audio, reference, TARGET_RATE, band=(args.f0, args.f1))
    if args.wav is not None:
        write_recording(args.wav, audio, {"recording": recorder.last, "purpose": "calibration chirp"})
    record = {
        "samplerate": TARGET_RATE, "time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "input_device": recorder.last.device, "output_device": out_name, "output_channel": args.output_channel,
        "channel_map": list(recorder.channel_map), "overruns": recorder.last.overruns,
        "chirp": {"seconds": args.chirp_seconds, "f0": args.f0, "f1": args.f1, "level": args.level},
        "gain_db": _round(result.gain_db), "delay_samples": _round(result.delay_samples),
        "relative_delay_samples": _round(result.relative_delay_samples), "gcc_phat_peak": _round(result.peak),
        "notes": "gain_db is relative to the median channel; delay_samples is each mic's lag (16 kHz samples) "
                 "behind the recording mark taken just before playback, output latency included; a gcc_phat_peak "
                 "well below 1 marks an unreliable channel.",
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    weak = [i + 1 for i, p in enumerate(result.peak) if p < 0.3]
    print(f"gain (dB rel. median): {_round(result.gain_db, 1)}")
    print(f"delay (samples @16k, rel. median): {_round(result.relative_delay_samples, 2)}")
    if weak:
        print(f"warning: weak GCC-PHAT peaks on mics {weak}; check those channels and the loudspeaker level")
    print(f"wrote {args.out}")
    return 0


def _round(values, digits: int = 3) -> list[float]:
    return [round(float(v), digits) for v in np.asarray(values)]
