"""Microphone layouts: which link each mic rides on, its offset and port axis in that frame.

A layout file is JSON: ``{"description": ..., "mics": [{"link": NAME, "offset": [x, y, z],
"axis": [x, y, z] (optional)}, ...]}`` with offsets in metres in the link frame (docs/gen3.md
§1 frames). Mics are listed in order: mic 1 first (the paper's numbering), so sub-array A is
entries 1–4 and the reference mic 16 is the last of 16.
"""

from __future__ import annotations

import dataclasses
import json
from importlib import resources
from pathlib import Path

import numpy as np

from armear_jax.arm.gen3 import LINKS

__all__ = ["MicLayout", "MOUNT_FRAMES", "default_layout", "load_layout"]

MOUNT_FRAMES = tuple(link.name for link in LINKS) + ("end_effector_link",)


@dataclasses.dataclass(frozen=True)
class MicLayout:
    """Immutable mic layout.

    Attributes:
      links: ``[C]`` names of the frame each mic is fixed to.
      offsets: ``[C, 3]`` metres in that frame.
      axes: ``[C, 3]`` unit port axes in that frame (outward normal).
      description: free text (how it was measured).
    """

    links: tuple[str, ...]
    offsets: np.ndarray
    axes: np.ndarray
    description: str = ""

    @property
    def num_mics(self) -> int:
        return len(self.links)

    def to_json(self) -> str:
        mics = [{"link": link, "offset": [float(v) for v in off], "axis": [float(v) for v in ax]}
                for link, off, ax in zip(self.links, self.offsets, self.axes, strict=True)]
        return json.dumps({"description": self.description, "mics": mics}, indent=2)


def _parse(data, source: str) -> MicLayout:
    if not isinstance(data, dict) or not isinstance(data.get("mics"), list) or not data["mics"]:
        raise ValueError(f"{source}: expected an object with a non-empty list `mics`; got {type(data).__name__}.")
    links, offsets, axes = [], [], []
    for i, mic in enumerate(data["mics"], start=1):
        where = f"{source}: mic {i}"
        if not isinstance(mic, dict) or "link" not in mic or "offset" not in mic:
            raise ValueError(f"{where}: expected {{'link': NAME, 'offset': [x, y, z]}}; got {mic!r}.")
        if mic["link"] not in MOUNT_FRAMES:
            raise ValueError(f"{where}: unknown link {mic['link']!r}; expected one of {', '.join(MOUNT_FRAMES)}.")
        offset = np.asarray(mic["offset"], dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise ValueError(f"{where}: `offset` must be 3 finite numbers in metres; got {mic['offset']!r}.")
        if np.linalg.norm(offset) > 0.5:
            raise ValueError(f"{where}: offset {offset.tolist()} is {np.linalg.norm(offset):.2f} m from the link "
                             f"origin; expected metres within 0.5 m (millimetres given?).")
        axis = np.asarray(mic.get("axis", [0.0, 0.0, 1.0]), dtype=float)
        if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-6:
            raise ValueError(f"{where}: `axis` must be a non-zero 3-vector; got {mic.get('axis')!r}.")
        links.append(mic["link"])
        offsets.append(offset)
        axes.append(axis / np.linalg.norm(axis))
    offsets_arr = np.stack(offsets)
    for i in range(len(links)):
        for j in range(i):
            if links[i] == links[j] and np.linalg.norm(offsets_arr[i] - offsets_arr[j]) < 1e-3:
                raise ValueError(f"{source}: mics {j + 1} and {i + 1} sit at the same place on {links[i]}.")
    return MicLayout(tuple(links), offsets_arr, np.stack(axes), str(data.get("description", "")))


def load_layout(path: str | Path) -> MicLayout:
    """Read and validate a layout JSON file (see the module docstring); errors name the mic at fault."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"layout file {path} does not exist.") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"layout file {path} is not valid JSON: {error}.") from None
    return _parse(data, str(path))


def default_layout() -> MicLayout:
    """The project's default 16-mic layout (``armear_jax/arm/data/default_layout.json``)."""
    text = resources.files("armear_jax.arm").joinpath("data/default_layout.json").read_text()
    return _parse(json.loads(text), "default_layout.json")
