"""One container style: every class the library defines is an immutable container of a known kind.

- NamedTuple: results and streaming state that JAX traces (pytrees, as optax's states);
- `equinox.Module`: models and scenes that carry arrays and methods (pytrees with fields);
- frozen dataclass: host-side configuration and reports, never traced;
- `flax.linen.Module` for the mask network, `enum.Enum` for statuses and names, exceptions.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import inspect
import pkgutil
import typing

import equinox as eqx
import flax.linen as nn

import armear_jax


def _library_classes():
    for info in pkgutil.walk_packages(armear_jax.__path__, "armear_jax."):
        if info.name.endswith("__main__"):
            continue  # runs the CLI
        module = importlib.import_module(info.name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ == module.__name__ and not cls.__name__.startswith("_"):
                yield cls


# Resources at the edge: each owns a loaded model (Whisper, MediaPipe) or a simulated device's state.
RESOURCES = {"armear_jax.asr.Transcriber", "armear_jax.vision.detect.FaceDetector",
             "armear_jax.simulation.SimulatedArm", "armear_jax.simulation.SimulatedMicrophones",
             "armear_jax.vision.camera.SimulatedCamera"}


def _kind(cls) -> str | None:
    if f"{cls.__module__}.{cls.__qualname__}" in RESOURCES:
        return "resource"
    if issubclass(cls, tuple) and hasattr(cls, "_fields"):
        return "namedtuple"
    if issubclass(cls, eqx.Module):
        return "equinox"
    if issubclass(cls, nn.Module):
        return "flax"
    if dataclasses.is_dataclass(cls):
        return "frozen dataclass" if cls.__dataclass_params__.frozen else None
    if issubclass(cls, (enum.Enum, Exception)) or getattr(cls, "_is_protocol", False):
        return "other"
    return None


def test_every_library_class_is_an_immutable_container_of_one_of_the_known_kinds():
    """Kills: a mutable dataclass, a plain class holding results, a dict-like result type added beside the
    NamedTuples."""
    classes = list(_library_classes())
    assert len(classes) > 40  # the walk reached the subpackages
    odd = sorted(f"{cls.__module__}.{cls.__qualname__}" for cls in classes if _kind(cls) is None)
    assert RESOURCES <= {f"{cls.__module__}.{cls.__qualname__}" for cls in classes}  # no stale exemption
    assert not odd, f"classes outside the container style (docs/extending.md, 'Containers'): {odd}"
