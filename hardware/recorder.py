"""16SoundsUSB capture (docs/gen3.md §6) through `sounddevice` (PortAudio), imported lazily.

The card streams 16 synchronized channels (UAC2, 8-96 kHz, default 48 kHz) as 24-bit samples in
32-bit frames. `Recorder` finds it by name substring, captures ``int32`` (or ``float32``) frames
into a timestamped `RingBuffer` from the PortAudio callback, counts overruns (the callback's
``status.input_overflow``) and reports them per `RecorderConfig.on_overrun`, applies a channel map
(device channel -> mic index), and returns ``[16, N]`` float32 at 16 kHz (48 kHz is resampled with
``scipy.signal.resample_poly``). `RealMicrophones` is the pipeline's `MicrophoneBackend`;
`write_recording` (`hardware.takes`, re-exported) writes a 16-channel WAV (FLAC only up to its 8-channel limit)
and a JSON sidecar.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from armear_jax.pipeline import Recording
from hardware.takes import TARGET_RATE, _now, pose_metadata, write_recording

__all__ = ["TARGET_RATE", "RecorderConfig", "RingBuffer", "OverrunError", "Recorder", "RecordingInfo",
           "RealMicrophones", "write_recording", "pose_metadata", "find_device", "load_sounddevice", "to_float"]

CHANNELS = 16
log = logging.getLogger("hardware.recorder")


class OverrunError(RuntimeError):
    """Input frames were dropped (PortAudio input overflow) and `on_overrun="raise"`."""


def load_sounddevice():
    """``import sounddevice`` lazily, with a clear error when it or the PortAudio library is missing."""
    try:
        import sounddevice
    except (ImportError, OSError) as error:
        raise ImportError(f"sounddevice is unavailable ({error}). Install it (`pip install sounddevice`, or the "
                          "project's [hardware] extra) and the PortAudio library (Debian/Ubuntu: "
                          "`sudo apt install libportaudio2`).") from error
    return sounddevice


@dataclasses.dataclass(frozen=True)
class RecorderConfig:
    """How to capture.

    Attributes:
      device: a name substring (case-insensitive; default the card's "16SoundsUSB") or a PortAudio index.
      samplerate: the device rate, 16000 or 48000 Hz (48 kHz is resampled to 16 kHz).
      dtype: ``"int32"`` (24-bit samples in 32-bit frames, scaled by 2^-31) or ``"float32"``.
      channel_map: ``[16]``, entry d = the 0-based mic index that device channel d carries (None: identity).
      on_overrun: ``"count"`` (only counted), ``"warn"`` (a warning) or ``"raise"`` (`OverrunError`).
      blocksize: frames per callback; buffer_seconds: ring-buffer length; latency: PortAudio's.
    """

    device: str | int = "16SoundsUSB"
    samplerate: int = 48_000
    dtype: str = "int32"
    channel_map: tuple[int, ...] | None = None
    on_overrun: str = "warn"
    blocksize: int = 1024
    buffer_seconds: float = 120.0
    latency: str | float = "high"

    def __post_init__(self):
        if self.samplerate not in (16_000, 48_000):
            raise ValueError(f"`samplerate` must be 16000 or 48000 Hz; got {self.samplerate}.")
        if self.dtype not in ("int32", "float32"):
            raise ValueError(f"`dtype` must be 'int32' or 'float32' (32-bit frames); got {self.dtype!r}.")
        if self.on_overrun not in ("count", "warn", "raise"):
            raise ValueError(f"`on_overrun` must be 'count', 'warn' or 'raise'; got {self.on_overrun!r}.")
        if self.channel_map is not None:
            mapping = tuple(int(m) for m in self.channel_map)
            if sorted(mapping) != list(range(CHANNELS)):
                raise ValueError(f"`channel_map` must be a permutation of 0..15 (device channel -> mic index); "
                                 f"got {list(self.channel_map)}.")
            object.__setattr__(self, "channel_map", mapping)


class RingBuffer:
    """Frames ``[capacity, C]`` written by the audio callback, with the absolute index and the
    timestamp (s, the stream's clock) of the first frame of every block; thread-safe."""

    def __init__(self, capacity: int, channels: int, dtype, samplerate: float):
        self.data = np.zeros((int(capacity), channels), dtype)
        self.capacity, self.written, self.samplerate = int(capacity), 0, float(samplerate)
        self.blocks: list[tuple[int, float]] = []  # (first frame index, timestamp)
        self._lock = threading.Lock()

    def write(self, frames: np.ndarray, timestamp: float) -> None:
        """Append ``[n, C]`` frames that started at `timestamp`."""
        n = len(frames)
        with self._lock:
            start = self.written % self.capacity
            head = min(n, self.capacity - start)
            self.data[start:start + head] = frames[:head]
            if head < n:
                self.data[:n - head] = frames[head:]
            self.blocks.append((self.written, float(timestamp)))
            if len(self.blocks) > 4096:
                del self.blocks[:2048]
            self.written += n

    def read(self, first: int, count: int) -> tuple[np.ndarray, float | None]:
        """Frames ``[count, C]`` from absolute index `first`, and the timestamp of frame `first`
        (from its block's; None if unknown). ValueError if they were overwritten or not written yet."""
        with self._lock:
            if first < self.written - self.capacity or first + count > self.written:
                raise ValueError(f"frames {first}..{first + count} are not in the ring buffer (written "
                                 f"{self.written}, capacity {self.capacity}); raise `buffer_seconds`.")
            index = (first + np.arange(count)) % self.capacity
            return self.data[index].copy(), self._timestamp(first)

    def _timestamp(self, frame: int) -> float | None:
        earlier = [(i, t) for i, t in self.blocks if i <= frame]
        if not earlier:
            return None
        index, stamp = earlier[-1]
        return stamp + (frame - index) / self.samplerate


@dataclasses.dataclass(frozen=True)
class RecordingInfo:
    """What a `record` call captured: the device, its rate, the stream timestamp and wall-clock time of
    the first frame, the overruns during the recording, and the channel map used."""

    device: str
    device_samplerate: int
    stream_time: float | None
    wall_time: str
    frames_device: int
    overruns: int
    channel_map: tuple[int, ...]


def find_device(sd, device: str | int = "16SoundsUSB", channels: int = CHANNELS,
                kind: str = "input") -> tuple[int, str]:
    """(index, name) of the first PortAudio device whose name contains `device` (case-insensitive) with
    at least `channels` `kind` ("input"/"output") channels; an int is taken as an index."""
    devices = list(sd.query_devices())
    key = f"max_{kind}_channels"
    if isinstance(device, int):
        if not 0 <= device < len(devices):
            raise ValueError(f"no PortAudio device {device}; there are {len(devices)}.")
        return device, devices[device]["name"]
    for index, info in enumerate(devices):
        if str(device).lower() in info["name"].lower() and info[key] >= channels:
            return index, info["name"]
    listed = ", ".join(f"{i}: {d['name']!r} ({d[key]} ch)" for i, d in enumerate(devices) if d[key] > 0) or "none"
    raise ValueError(f"no {kind} device named like {device!r} with >= {channels} channels; {kind} devices: {listed}. "
                     "Is the 16SoundsUSB plugged in (`arecord -l` lists '16SoundsUSB Audio 2.0')?")


def to_float(frames: np.ndarray) -> np.ndarray:
    """32-bit frames ``[N, C]`` (int32 full scale 2^31, or float) -> float32 in [-1, 1)."""
    if frames.dtype == np.int32:
        return (frames.astype(np.float64) / 2**31).astype(np.float32)
    return frames.astype(np.float32)


class Recorder:
    """Capture from the 16SoundsUSB. ``record(seconds)`` opens a stream for one take; inside
    ``with recorder:`` (or after `start()`) the stream runs continuously into the ring buffer and
    ``record`` returns the next `seconds`. `sd` injects a sounddevice-like module (tests)."""

    def __init__(self, config: RecorderConfig = RecorderConfig(), sd=None):
        self.config, self._sd = config, sd
        self.overruns = 0  # input overflows since this Recorder was made
        self.overrun_frames: list[int] = []  # the stream frame index at each overflow (since start())
        self.last: RecordingInfo | None = None
        self._stream = self._buffer = None
        self._device = None

    @property
    def sd(self):
        if self._sd is None:
            self._sd = load_sounddevice()
        return self._sd

    @property
    def device(self) -> tuple[int, str]:
        """(PortAudio index, name) of the capture device, found on first use."""
        if self._device is None:
            self._device = find_device(self.sd, self.config.device, CHANNELS)
        return self._device

    @property
    def channel_map(self) -> tuple[int, ...]:
        return self.config.channel_map or tuple(range(CHANNELS))

    # ---------------------------------------------------------------- stream
    def _callback(self, indata, frames, time_info, status):
        if status and getattr(status, "input_overflow", False):
            self.overruns += 1
            self.overrun_frames.append(self._buffer.written)
        stamp = getattr(time_info, "inputBufferAdcTime", None)
        self._buffer.write(np.asarray(indata), time.monotonic() if not stamp else float(stamp))

    def start(self) -> Recorder:
        """Open and start the input stream (the ring buffer starts empty)."""
        if self._stream is not None:
            return self
        cfg, sd = self.config, self.sd
        index, name = self.device
        try:
            sd.check_input_settings(device=index, channels=CHANNELS, dtype=cfg.dtype, samplerate=cfg.samplerate)
        except Exception as error:
            raise ValueError(f"{name!r} refuses {CHANNELS} ch, {cfg.dtype}, {cfg.samplerate} Hz: {error}") from error
        self._buffer = RingBuffer(int(cfg.buffer_seconds * cfg.samplerate), CHANNELS, np.dtype(cfg.dtype),
                                  cfg.samplerate)
        self.overrun_frames = []
        self._stream = sd.InputStream(device=index, channels=CHANNELS, samplerate=cfg.samplerate, dtype=cfg.dtype,
                                      blocksize=cfg.blocksize, latency=cfg.latency, callback=self._callback)
        self._stream.start()
        log.info("capturing %d ch at %d Hz (%s) from %r", CHANNELS, cfg.samplerate, cfg.dtype, name)
        return self

    def stop(self) -> None:
        """Stop and close the stream (idempotent)."""
        stream, self._stream = self._stream, None
        if stream is not None:
            try:
                stream.stop()
            finally:
                stream.close()

    def __enter__(self) -> Recorder:
        return self.start()

    def __exit__(self, *exc) -> bool:
        self.stop()
        return False

    @property
    def frames_written(self) -> int:
        """Device frames captured since `start()` (0 before)."""
        return 0 if self._buffer is None else self._buffer.written

    # ---------------------------------------------------------------- takes
    def record(self, seconds: float, timeout_s: float | None = None) -> np.ndarray:
        """Capture `seconds` of audio -> ``[16, N]`` float32 at 16 kHz, N = round(seconds * 16000), rows
        in mic order (the channel map applied). `last` tells the timestamp and overruns."""
        if not seconds > 0:
            raise ValueError(f"`seconds` must be > 0; got {seconds}.")
        own = self._stream is None
        if own:
            self.start()
        try:
            return self.take(0 if own else self.frames_written, seconds, timeout_s)
        finally:
            if own:
                self.stop()

    def take(self, first: int, seconds: float, timeout_s: float | None = None) -> np.ndarray:
        """Like `record`, from absolute device frame `first` of the running stream (e.g. a mark
        taken before playing a test signal); waits until the frames are there."""
        cfg = self.config
        count = int(round(seconds * cfg.samplerate))
        deadline = time.monotonic() + (seconds + 5.0 if timeout_s is None else timeout_s)
        while self.frames_written < first + count:
            if time.monotonic() > deadline:
                raise TimeoutError(f"the stream delivered {self.frames_written - first} of {count} frames in time; "
                                   "is the device still streaming?")
            time.sleep(0.01)
        frames, stamp = self._buffer.read(first, count)
        overruns = sum(first < k < first + count for k in self.overrun_frames)  # frames lost just before frame k
        self.last = RecordingInfo(self.device[1], cfg.samplerate, stamp, _now(), count, overruns, self.channel_map)
        self._report_overruns(overruns)
        return self._to_mics(frames)

    def device_frames(self, first: int, count: int) -> np.ndarray:
        """Device frames ``first .. first + count - 1`` of the running stream as ``[16, count]`` float32 in mic
        order at the *device* rate, not resampled (a stream that reads chunk after chunk resamples across their
        edges itself, `hardware.listen_io.LiveCapture`). ValueError when they are not, or no longer, in the ring
        buffer; poll `frames_written` to wait for them."""
        if self._buffer is None:
            raise ValueError("the stream is not running; call start() (or use `with recorder:`) first.")
        frames, _ = self._buffer.read(first, count)
        return self._mic_order(frames)

    def _mic_order(self, frames: np.ndarray) -> np.ndarray:
        """Device frames ``[N, 16]`` -> ``[16, N]`` float32 in mic order (the channel map applied)."""
        audio = np.empty((CHANNELS, len(frames)), np.float32)
        audio[list(self.channel_map)] = to_float(frames).T
        return audio

    def _to_mics(self, frames: np.ndarray) -> np.ndarray:
        """Device frames ``[N, 16]`` -> ``[16, N']`` float32 at 16 kHz in mic order."""
        audio = self._mic_order(frames)
        if self.config.samplerate != TARGET_RATE:
            from scipy.signal import resample_poly

            audio = resample_poly(audio, TARGET_RATE, self.config.samplerate, axis=-1).astype(np.float32)
        return audio

    def _report_overruns(self, count: int) -> None:
        if count == 0:
            return
        message = f"{count} input overrun(s) during the recording: frames were dropped (raise `blocksize`/`latency`)"
        if self.config.on_overrun == "raise":
            raise OverrunError(message)
        if self.config.on_overrun == "warn":
            warnings.warn(message, RuntimeWarning, stacklevel=3)
        log.info(message)


class RealMicrophones:
    """The pipeline's `MicrophoneBackend` on a `Recorder`: each ``record(q)`` captures `seconds` and
    returns a `Recording` ``[16, N]`` at 16 kHz with the pose `q` attached (speech/noise None); with
    `save_dir`, every take is also written as ``take_NNN.wav`` + sidecar."""

    def __init__(self, recorder: Recorder | None = None, seconds: float = 5.0, save_dir: str | Path | None = None):
        self.recorder = recorder or Recorder()
        self.seconds, self.save_dir, self.takes = float(seconds), save_dir, 0

    def record(self, q) -> Recording:
        q = np.asarray(q, float)
        audio = self.recorder.record(self.seconds)
        if self.save_dir is not None:
            info = self.recorder.last
            write_recording(Path(self.save_dir) / f"take_{self.takes:03d}.wav", audio,
                            {"pose": pose_metadata(q), "recording": info})
        self.takes += 1
        return Recording(audio, q)
