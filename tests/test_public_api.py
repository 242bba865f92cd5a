import importlib
import inspect

import armear_jax

MODULES = ["beamforming", "covariance", "grids", "localisation", "mask_net", "masks", "metrics", "numerics",
           "steering", "stft", "synthetic"]


def test_vision_public_names_are_exported_and_documented():
    from armear_jax import vision

    for name in ["models", "detect"]:
        module = importlib.import_module(f"armear_jax.vision.{name}")
        assert module.__doc__, name
        for public in module.__all__:
            obj = getattr(module, public)
            assert getattr(vision, public) is obj, f"vision.{name}.{public} not re-exported"
            if inspect.isfunction(obj) or inspect.isclass(obj):
                assert obj.__doc__, f"vision.{name}.{public} has no docstring"


def test_room_public_names_are_exported_and_documented():
    from armear_jax import room

    for name in ["shoebox", "propagation", "directivity", "fields", "industrial", "scenes", "experiments"]:
        module = importlib.import_module(f"armear_jax.room.{name}")
        assert module.__doc__, name
        for public in module.__all__:
            obj = getattr(module, public)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                assert obj.__doc__, f"room.{name}.{public} has no docstring"
            if inspect.isfunction(obj):
                assert getattr(room, public) is obj, f"room.{name}.{public} not re-exported from armear_jax.room"


def test_arm_public_names_are_exported_and_documented():
    from armear_jax import arm

    for name in ["gen3", "ik", "kinematics", "kortex", "layout", "listening", "poses", "safety", "scene"]:
        module = importlib.import_module(f"armear_jax.arm.{name}")
        assert module.__doc__, name
        for public in module.__all__:
            obj = getattr(module, public)
            if inspect.isfunction(obj):
                assert obj.__doc__, f"arm.{name}.{public} has no docstring"
                assert getattr(arm, public) is obj, f"arm.{name}.{public} not re-exported from armear_jax.arm"


def test_pipeline_and_simulation_names_are_documented():
    for name in ["pipeline", "simulation", "asr"]:
        module = importlib.import_module(f"armear_jax.{name}")
        assert module.__doc__, name
        for public in module.__all__:
            obj = getattr(module, public)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                assert obj.__doc__, f"{name}.{public} has no docstring"


def test_every_public_name_is_exported_and_documented():
    for name in MODULES:
        module = importlib.import_module(f"armear_jax.{name}")
        assert module.__doc__, name
        for public in module.__all__:
            assert getattr(armear_jax, public) is getattr(module, public), f"{name}.{public} not re-exported"
            obj = getattr(module, public)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                assert obj.__doc__, f"{name}.{public} has no docstring"
