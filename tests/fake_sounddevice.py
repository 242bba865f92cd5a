"""An in-process fake of the `sounddevice` surface `hardware.recorder` uses.

`FakeSoundDevice(source)` lists a 16SoundsUSB next to a laptop card; its `InputStream` runs the
callback on a thread with blocks of `source` (an array ``[N, 16]`` in [-1, 1) that repeats, or a
callable ``(first, n) -> [n, 16]``) converted to the stream's dtype, with ``status.input_overflow``
set on the blocks listed in `overflow_blocks`, paced at `speedup` times real time (None: as fast as
possible). `play(...)` records what was played and,
with `echo=(gains [16], delays [16] device samples)`, adds the played signal into later input blocks.
"""

from __future__ import annotations

import threading
import time
import types

import numpy as np


class PortAudioError(Exception):
    pass


class FakeSoundDevice:
    def __init__(self, source, samplerate: int = 48_000, name: str = "16SoundsUSB Audio 2.0",
                 overflow_blocks=(), speedup: float | None = 50.0, echo=None, rates=(16_000, 48_000)):
        self.source, self.samplerate, self.name = source, samplerate, name
        self.overflow_blocks, self.speedup, self.echo, self.rates = set(overflow_blocks), speedup, echo, rates
        self.streams: list[FakeInputStream] = []
        self.played: list[dict] = []
        self.PortAudioError = PortAudioError

    def query_devices(self):
        return [{"name": "HDA Intel PCH: ALC3246 Analog (hw:0,0)", "max_input_channels": 2, "max_output_channels": 2},
                {"name": f"{self.name}: USB Audio (hw:1,0)", "max_input_channels": 16, "max_output_channels": 4}]

    def check_input_settings(self, device=None, channels=None, dtype=None, samplerate=None, **_):
        if samplerate not in self.rates or channels != 16 or device != 1:
            raise PortAudioError(f"Invalid sample rate / channels / device ({samplerate}, {channels}, {device})")

    def InputStream(self, **kwargs):  # sounddevice's name
        stream = FakeInputStream(self, **kwargs)
        self.streams.append(stream)
        return stream

    def play(self, data, samplerate=None, device=None, mapping=None, blocking=False, **_):
        stream = self.streams[-1] if self.streams else None
        with (stream.lock if stream else threading.Lock()):
            start = stream.position if stream else 0
            self.played.append({"data": np.asarray(data), "samplerate": samplerate, "device": device,
                                "mapping": mapping, "start": start})
        if blocking and self.speedup:
            time.sleep(len(data) / samplerate / self.speedup)

    def frames(self, first: int, n: int) -> np.ndarray:
        """The input frames ``[n, 16]`` (float) at absolute index `first`: the source plus echoes."""
        if callable(self.source):
            out = np.asarray(self.source(first, n), float)
        else:
            index = (first + np.arange(n)) % len(self.source)
            out = np.asarray(self.source, float)[index]
        if self.echo is not None:
            gains, delays = self.echo
            for played in self.played:
                signal = played["data"][:, 0]
                for c in range(16):
                    k = first + np.arange(n) - played["start"] - int(delays[c])
                    inside = (k >= 0) & (k < len(signal))
                    out[inside, c] += gains[c] * signal[k[inside]]
        return out


class FakeInputStream:
    def __init__(self, device_module, device=None, channels=16, samplerate=48_000, dtype="int32", blocksize=1024,
                 callback=None, **_):
        self.fake, self.device, self.channels, self.samplerate = device_module, device, channels, samplerate
        self.dtype, self.blocksize, self.callback = np.dtype(dtype), blocksize or 1024, callback
        self.position, self.blocks, self.lock = 0, 0, threading.Lock()
        self.running = self.closed = False
        self._thread = None

    def _convert(self, block: np.ndarray) -> np.ndarray:
        if self.dtype == np.int32:
            return np.clip(np.round(block * 2**31), -2**31, 2**31 - 1).astype(np.int32)
        return block.astype(self.dtype)

    def _run(self):
        period = self.blocksize / self.samplerate / self.fake.speedup if self.fake.speedup else 0.0
        while self.running:
            with self.lock:
                block = self._convert(self.fake.frames(self.position, self.blocksize))
                info = types.SimpleNamespace(inputBufferAdcTime=100.0 + self.position / self.samplerate)
                self.callback(block, self.blocksize, info, _Flags(self.blocks in self.fake.overflow_blocks))
                self.position += self.blocksize
                self.blocks += 1
            time.sleep(period)

    def start(self):
        self.running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def stop(self):
        self.running = False
        if self._thread is not None:
            self._thread.join(2.0)

    def close(self):
        self.closed = True


class _Flags:
    def __init__(self, overflow: bool):
        self.input_overflow = overflow

    def __bool__(self):
        return self.input_overflow
