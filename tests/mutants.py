"""Mutation check: plant one known bug at a time and require the tests that guard it to fail.

    python -m tests.mutants            # every mutant (about 25 minutes on 2 cores)
    python -m tests.mutants --list     # the mutants and their guards
    python -m tests.mutants mvdr_is_reference_mic ssl_says_zero

Each mutant replaces one exact snippet of the library (the snippet must occur exactly once, so a refactor that
moves it makes the check fail loudly instead of testing nothing) in a copy of the working tree under a temporary
folder, then runs each of its guards (pytest node ids or files) there. A mutant is *caught* when every one of its
guards fails; a guard that passes lets it survive. Before the mutants, the guards run once on the unmutated copy
and must pass (`--no-baseline` skips that). Exit status 0 only when every mutant is caught. Progress goes to
stderr; a table (name, guards failed, seconds) to stdout.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclasses.dataclass(frozen=True)
class Mutant:
    name: str
    what: str
    path: str
    edits: tuple[tuple[str, str], ...]  # (exact snippet, replacement) pairs
    guards: tuple[str, ...]


MUTANTS = (
    Mutant("mvdr_is_reference_mic", "the MVDR returns the reference microphone unchanged",
           "armear_jax/beamforming.py",
           (("    return safe_divide(numerator[:, :, reference], jnp.broadcast_to(trace, numerator.shape[:2]))",
             "    return jnp.broadcast_to(jax.nn.one_hot(reference, phi_xx.shape[-1], dtype=phi_xx.dtype), "
             "phi_xx.shape[:2])"),),
           ("tests/test_invariance.py::test_mvdr_beats_the_reference_mic_at_every_level",
            "tests/test_pipeline.py::test_the_whole_pipeline_at_0_db_in_a_small_room",
            "tests/test_cli.py::test_demo_runs_the_whole_system_and_writes_a_report",
            "tests/test_cli_user_data.py::test_enhance_improves_si_sdr_and_resamples",
            "tests/test_hardware_run.py::test_sim_backend_runs_the_pipeline_and_writes_a_summary")),
    Mutant("masks_are_half", "the masker returns 0.5 everywhere",
           "armear_jax/mask_net.py",
           (("    masks = MaskNet(config).apply(variables, features.astype(jnp.float32), train=False)",
             "    masks = jnp.full(features.shape, 0.5, jnp.float32)"),),
           ("tests/test_mask_net.py::test_shipped_masks_beat_a_constant_mask_on_held_out_mixtures",)),
    Mutant("masker_ignores_level", "the masker sees the raw input level (no level normalisation)",
           "armear_jax/mask_net.py",
           (("    features = jnp.swapaxes(log_magnitude(normalise_level(spectrum)), 1, 2)  # [C, T, F]",
             "    features = jnp.swapaxes(log_magnitude(spectrum), 1, 2)  # [C, T, F]"),),
           ("tests/test_mask_net.py::test_shipped_masks_do_not_depend_on_the_input_level",)),
    Mutant("optimiser_gradient_zero", "the pose optimiser's gradient is zero",
           "armear_jax/pose_optimisation/optimiser.py",
           (("            grad = jnp.where(jnp.isfinite(grad), grad, 0.0)",
             "            grad = jnp.zeros_like(grad)"),),
           ("tests/test_pose_optimisation.py::test_the_optimiser_improves_a_deliberately_bad_start",)),
    Mutant("ssl_says_zero", "SSL always says 0 degrees",
           "armear_jax/pipeline.py",
           (("    median = float(np.rad2deg(median_azimuth(frames))) % 360.0",
             "    median = 0.0"),),
           ("tests/test_pipeline.py::test_the_whole_pipeline_at_0_db_in_a_small_room",
            "tests/test_cli_user_data.py::test_localize_finds_the_talker")),
    Mutant("ik_returns_start", "IK returns its start",
           "armear_jax/arm/ik.py",
           (("        (q, _, cost), _ = jax.lax.scan(step, init, None, length=iterations)",
             "        (q, _, cost) = init"),),
           ("tests/test_arm.py::test_ik_round_trip_on_100_reachable_targets",)),
    Mutant("stft_drops_a_frame", "the STFT drops its last frame",
           "armear_jax/stft.py",
           (("    t = num_frames(num_samples, config)\n",
             "    t = num_frames(num_samples, config) - 1\n"),),
           ("tests/test_stft.py",)),
    Mutant("solver_scale_dependent", "the Hermitian solve without equilibration, rounding the pivot against 1",
           "armear_jax/numerics.py",
           (("        return jnp.where(off_pivot, augmented - factor * pivot_row, pivot_row)",
             "        factor = column - (~off_pivot).astype(a.dtype)\n"
             "        return augmented - factor * pivot_row"),
            ("    y = _gauss_jordan(scale[..., :, None] * a * scale[..., None, :], scale[..., :, None] * b)\n"
             "    return scale[..., :, None] * y",
             "    return _gauss_jordan(a, b)")),
           ("tests/test_invariance.py::test_solver_matches_float64_at_every_scale",
            "tests/test_invariance.py::test_mvdr_output_and_reference_are_level_invariant")),
    Mutant("loading_absolute", "diagonal loading with an absolute constant beside the relative one",
           "armear_jax/numerics.py",
           (("    load = relative * trace / c + absolute\n",
             "    load = relative * trace / c + absolute + tiny(a.dtype)\n"),),
           ("tests/test_invariance.py::test_mvdr_output_and_reference_are_level_invariant",)),
    Mutant("phat_floor_absolute", "the PHAT floor is an absolute constant",
           "armear_jax/numerics.py",
           (("    floor = jnp.maximum(tiny(x.dtype) ** 2 * power, negligible(x.dtype) ** 2)",
             "    floor = jnp.asarray(tiny(x.dtype) ** 2, _real_dtype(x.dtype))"),),
           ("tests/test_invariance.py::test_srp_maps_and_azimuth_are_level_and_length_invariant",)),
    Mutant("proxy_floor_absolute", "the SDR proxy's floor is an absolute constant beside the powers",
           "armear_jax/pose_optimisation/proxies.py",
           (("(jnp.sum(distortion + noise) + 1e-12 * jnp.sum(target))", "(jnp.sum(distortion + noise) + 1e-12)"),),
           ("tests/test_invariance.py::test_pose_objectives_are_level_invariant",)),
    Mutant("scattering_phase_conjugate", "the links' scattered wave has the e^{-jωt} sign (the conjugate convention)",
           "armear_jax/room/scattering.py",
           (("    return 1.0 + cplx(-prefactor * jnp.sin(phase), prefactor * jnp.cos(phase)) * total",
             "    return 1.0 + jnp.conj(cplx(-prefactor * jnp.sin(phase), prefactor * jnp.cos(phase)) * total)"),),
           ("tests/test_scattering.py::test_sphere_matches_the_exact_series_up_to_4_khz",)),
    Mutant("room_tone_ignores_rating", "the room tone's level does not follow its RC rating",
           "armear_jax/room/realism/floors.py",
           (("    s_1k = P_REF**2 * 10.0 ** (rc / 10.0) / _OCTAVE_WIDTH_1K",
             "    s_1k = P_REF**2 * 10.0 ** (35.0 / 10.0) / _OCTAVE_WIDTH_1K"),),
           ("tests/test_realism_floors.py::test_room_tone_level_and_spectrum_follow_the_rc_curve",)),
)


def _copy_tree(target: Path) -> None:
    """The tracked and untracked-but-not-ignored files of the working tree (what CI and the device see)."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                            capture_output=True).stdout.decode().split("\0")
    for name in filter(None, listed):
        source = ROOT / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)


def _apply(tree: Path, mutant: Mutant) -> None:
    path = tree / mutant.path
    text = path.read_text()
    for old, new in mutant.edits:
        count = text.count(old)
        if count != 1:
            raise SystemExit(f"mutant {mutant.name}: the snippet occurs {count} times in {mutant.path}; expected "
                             f"exactly once (update tests/mutants.py after a refactor):\n{old}")
        text = text.replace(old, new)
    path.write_text(text)


def _run_guard(tree: Path, guard: str) -> tuple[bool, str]:
    """(failed, last lines) for one guard run in `tree`, importing the copy's packages, not the installed ones."""
    env = dict(os.environ, PYTHONPATH=str(tree), JAX_PLATFORMS="cpu", MUJOCO_GL="egl",
               JAX_COMPILATION_CACHE_DIR=str(tree.parent / "jax-cache"))  # unmutated programs compile once
    result = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", guard],
                            cwd=tree, env=env, capture_output=True, text=True)
    tail = "\n".join((result.stdout + result.stderr).strip().splitlines()[-3:])
    return result.returncode != 0, tail


def _check_imports_the_copy(tree: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(tree))
    found = subprocess.run([sys.executable, "-c", "import armear_jax; print(armear_jax.__file__)"], cwd=tree,
                           env=env, capture_output=True, text=True, check=True).stdout.strip()
    if not Path(found).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"the copy imports armear_jax from {found}, not from {tree}; mutants would test nothing.")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help="mutants to run (default: all)")
    parser.add_argument("--list", action="store_true", help="list the mutants and their guards")
    parser.add_argument("--no-baseline", action="store_true", help="skip the guards' run on the unmutated tree")
    args = parser.parse_args(argv)
    known = {m.name: m for m in MUTANTS}
    unknown = [n for n in args.names if n not in known]
    if unknown:
        parser.error(f"unknown mutants {unknown}; expected some of {sorted(known)}")
    chosen = [known[n] for n in args.names] or list(MUTANTS)
    if args.list:
        for m in chosen:
            print(f"{m.name}: {m.what}\n  in {m.path}; guards: {', '.join(m.guards)}")
        return 0
    with tempfile.TemporaryDirectory(prefix="armear-mutants-") as scratch:
        pristine = Path(scratch) / "pristine"
        _copy_tree(pristine)
        _check_imports_the_copy(pristine)
        if not args.no_baseline:
            for guard in sorted({g for m in chosen for g in m.guards}):
                print(f"baseline: {guard} ...", file=sys.stderr, flush=True)
                failed, tail = _run_guard(pristine, guard)
                if failed:
                    print(f"the guard {guard} fails without any mutant:\n{tail}", file=sys.stderr)
                    return 2
        rows = []
        for i, mutant in enumerate(chosen, 1):
            tree = Path(scratch) / mutant.name
            shutil.copytree(pristine, tree)
            _apply(tree, mutant)
            start, failures = time.perf_counter(), []
            for guard in mutant.guards:
                print(f"[{i}/{len(chosen)}] {mutant.name}: {guard} ...", file=sys.stderr, flush=True)
                failed, _ = _run_guard(tree, guard)
                failures.append(failed)
            rows.append((mutant, sum(failures), len(failures), time.perf_counter() - start))
            shutil.rmtree(tree)
    caught = sum(f == n for _, f, n, _ in rows)
    print(f"{'mutant':<26} {'guards failed':>13} {'s':>6}  what")
    for mutant, failed, total, seconds in rows:
        verdict = "" if failed == total else "  SURVIVED"
        print(f"{mutant.name:<26} {failed:>6} of {total:<4} {seconds:>6.0f}  {mutant.what}{verdict}")
    print(f"caught {caught} of {len(rows)} mutants")
    return 0 if caught == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
