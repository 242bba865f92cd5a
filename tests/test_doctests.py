"""The docstring examples of the core numerical modules run, pass and exist (doctests as specs).

Each core function shows what it does on a tiny seeded input: the shapes it returns and, where cheap, one
property (perfect reconstruction, Hermitian SCMs, the MVDR's distortionless response, the SRP peak at the
talker, a rotation matrix from the kinematics). Run under this directory's conftest: x64 on, strict rank and
dtype promotion, so the examples hold in both precisions.
"""

import doctest
import importlib

import pytest

# module -> the functions whose docstrings must carry an example
CORE = {
    "armear_jax.stft": ["stft", "istft"],
    "armear_jax.masks": ["ideal_ratio_mask", "pool_masks", "floor_mask"],
    "armear_jax.covariance": ["spatial_covariance", "masked_scms", "online_scm_update", "online_scms"],
    "armear_jax.localisation": ["srp_weights", "srp_phat_map", "srp_phat_integrated", "whitened_scm",
                                "whitened_srp_phat_map", "localisation_map", "peak_directions"],
    "armear_jax.beamforming": ["mvdr_weights", "mvdr_weights_per_reference", "beamformer_weights",
                               "apply_weights", "output_snr", "predicted_distortion"],
    "armear_jax.arm.kinematics": ["forward_kinematics", "mic_positions"],
}
FLAGS = doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS


@pytest.mark.parametrize("name", sorted(CORE))
def test_the_module_examples_pass(name):
    module = importlib.import_module(name)
    failed, attempted = doctest.testmod(module, optionflags=FLAGS, report=False)
    assert attempted > 0, f"{name} has no docstring examples"
    assert failed == 0, f"{failed} of {attempted} examples in {name} failed (the report is in the captured stdout)"


@pytest.mark.parametrize("name", sorted(CORE))
def test_every_core_function_has_an_example(name):
    module = importlib.import_module(name)
    tests = {test.name.rsplit(".", 1)[-1]: test for test in doctest.DocTestFinder().find(module)}
    missing = [f for f in CORE[name] if f not in tests or not tests[f].examples]
    assert not missing, f"{name}: no `>>>` example in {missing}"
