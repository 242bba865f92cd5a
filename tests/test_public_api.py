import importlib
import inspect

import armear_jax

MODULES = ["beamforming", "covariance", "grids", "localisation", "masks", "metrics", "numerics", "steering",
           "stft", "synthetic"]


def test_every_public_name_is_exported_and_documented():
    for name in MODULES:
        module = importlib.import_module(f"armear_jax.{name}")
        assert module.__doc__, name
        for public in module.__all__:
            assert getattr(armear_jax, public) is getattr(module, public), f"{name}.{public} not re-exported"
            obj = getattr(module, public)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                assert obj.__doc__, f"{name}.{public} has no docstring"
