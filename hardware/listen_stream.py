"""The stream behind `armear listen`: `Streamer` feeds `armear_jax.streaming.process` chunk after chunk (one
compiled program: every call is `chunk_hops` hops, the last one padded with silence), turns each chunk's
`StreamOutput` into one JSON-able record per hop (`frame_records`), and at the end drains the latency so the
enhanced signal lines up with the input; `azimuth_line` is the live view's one line.
"""

from __future__ import annotations

import math
import time

import numpy as np

from armear_jax import streaming as S

__all__ = ["Streamer", "frame_records", "azimuth_line"]

BAR = 36  # columns of the azimuth bar: 10 degrees each


def _num(value, digits: int | None = None, significant: int | None = None):
    value = float(value)
    if not math.isfinite(value):
        return None
    return round(value, digits) if significant is None else float(f"{value:.{significant}g}")


def frame_records(out, first: int, count: int, hop: int, rate: float) -> list[dict]:
    """Records of hops ``first .. first + count - 1`` from a chunk's `StreamOutput` (numpy, leading axis >=
    count): `time_s` is the end of the hop (its pose's time, `room.moving.hop_joints`)."""
    records = []
    for k in range(count):
        records.append({
            "hop": first + k, "time_s": round((first + k + 1) * hop / rate, 4),
            "azimuth_deg": _num(out.azimuth_deg[k], 2), "tracked_deg": _num(out.tracked_deg[k], 2),
            "activity": _num(out.activity[k], 4), "active": bool(out.active[k]), "started": bool(out.started[k]),
            "stopped": bool(out.stopped[k]), "input_db": _num(out.input_db[k], 2),
            "output_db": _num(out.output_db[k], 2), "peak": _num(out.peak[k], significant=6)})
    return records


def azimuth_line(time_s: float, tracked_deg: float | None, active: bool, input_db: float | None,
                 width: int = BAR) -> str:
    """``"  12.34 s |---------^--------------------------|  90.0 deg ACTIVE  -23.4 dB"``: the bar spans 0..360
    degrees left to right, `width` bins centred on multiples of ``360 / width`` (10 degrees at 36), the caret at the
    bin of the tracked azimuth (none while unknown)."""
    bar = ["-"] * width
    if tracked_deg is not None and math.isfinite(tracked_deg):
        bar[int(math.floor((tracked_deg % 360.0) * width / 360.0 + 0.5)) % width] = "^"
        where = f"{tracked_deg % 360.0:5.1f} deg"
    else:
        where = "  --- deg"
    level = "   --- dB" if input_db is None else f"{input_db:6.1f} dB"
    return f"{time_s:7.2f} s |{''.join(bar)}| {where} {'ACTIVE' if active else 'quiet '} {level}"


class Streamer:
    """`process` chunk after chunk from `stream_init`: `feed` takes exactly one chunk ``[16, chunk_hops · hop]``,
    `finish` takes the rest (any length) and drains; both return that audio's frame records. `joints(first,
    count)` gives the hops' joint angles ``[count, 7]``. Wall time of the calls is summed in `process_s`, the
    first call's compilation (`warm_up`) apart in `compile_s`."""

    def __init__(self, config: S.StreamConfig, params: S.StreamParams, joints, chunk_hops: int, channels: int = 16):
        if chunk_hops < 1:
            raise ValueError(f"--chunk-hops must be >= 1; got {chunk_hops}.")
        self.config, self.params, self.joints, self.chunk_hops = config, params, joints, int(chunk_hops)
        self.hop, self.rate = config.stft.hop, float(config.sample_rate)
        self.channels = channels
        self.state = S.stream_init(config, channels)
        self.hops = 0  # hops processed, the padding included
        self.samples = 0  # input samples taken
        self.starts = self.stops = 0
        self.last: dict | None = None
        self.process_s = self.compile_s = 0.0
        self.finished = False
        self._enhanced: list[np.ndarray] = []

    @property
    def chunk_samples(self) -> int:
        return self.chunk_hops * self.hop

    def warm_up(self) -> None:
        """Compile the chunk's program on silence (the state is left as it was)."""
        import jax

        t0 = time.perf_counter()
        zeros = np.zeros((self.channels, self.chunk_samples), np.float32)
        jax.block_until_ready(S.process(self.config, self.params, self.state, zeros, self.joints(0, self.chunk_hops)))
        self.compile_s += time.perf_counter() - t0

    def _run(self, audio: np.ndarray, real_hops: int) -> list[dict]:
        import jax

        first = self.hops
        t0 = time.perf_counter()
        state, out = S.process(self.config, self.params, self.state, audio, self.joints(first, self.chunk_hops))
        out = jax.device_get(out)
        self.process_s += time.perf_counter() - t0
        self.state, self.hops = state, self.hops + self.chunk_hops
        self._enhanced.append(np.asarray(out.enhanced, np.float32).reshape(-1))
        records = frame_records(out, first, real_hops, self.hop, self.rate)
        self.starts += sum(r["started"] for r in records)
        self.stops += sum(r["stopped"] for r in records)
        self.last = records[-1] if records else self.last
        return records

    def feed(self, audio: np.ndarray) -> list[dict]:
        """One whole chunk ``[16, chunk_samples]`` -> its `chunk_hops` records."""
        if self.finished:
            raise ValueError("the stream is finished; start a new Streamer.")
        audio = np.asarray(audio, np.float32)
        if audio.shape != (self.channels, self.chunk_samples):
            raise ValueError(f"a chunk must be [{self.channels}, {self.chunk_samples}]; got {list(audio.shape)}.")
        records = self._run(audio, self.chunk_hops)
        self.samples += self.chunk_samples
        return records

    def finish(self, audio: np.ndarray | None = None) -> list[dict]:
        """The rest of the input (any length; its last hop padded with silence), then silence until the output
        has caught up with the input by `streaming.latency_samples`; the records of the input's hops only."""
        audio = np.zeros((self.channels, 0), np.float32) if audio is None else np.asarray(audio, np.float32)
        records = []
        while audio.shape[1] >= self.chunk_samples:
            records += self.feed(audio[:, :self.chunk_samples])
            audio = audio[:, self.chunk_samples:]
        self.finished = True
        size = audio.shape[1]
        if size:
            padded = np.zeros((self.channels, self.chunk_samples), np.float32)
            padded[:, :size] = audio
            records += self._run(padded, -(-size // self.hop))
            self.samples += size
        silence = np.zeros((self.channels, self.chunk_samples), np.float32)
        while self.hops * self.hop < self.samples + S.latency_samples(self.config):
            self._run(silence, 0)
        return records

    def enhanced(self) -> np.ndarray:
        """The enhanced signal ``[samples]`` aligned with the input (the latency dropped, drained at the end)."""
        lag = S.latency_samples(self.config)
        signal = np.concatenate(self._enhanced) if self._enhanced else np.zeros(0, np.float32)
        return signal[lag:lag + self.samples]
