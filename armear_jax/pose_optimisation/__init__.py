"""Beyond the paper: score an arm pose by its predicted MVDR quality and optimise it by gradient.

joint angles ``q [7]`` → mic positions (forward kinematics) → transfer functions of the talker and each noise
source → a score in dB → safe multi-start Adam over the poses. One module per part:

- `scene`: `PoseScene`, what a pose is scored against (room, sources, their spectra and the floors), built by
  `pose_scene` from a `room.Scene`.
- `expected`: `expected_sdr`, the default objective: the oracle-mask MVDR's expected SDR with the renderer's
  images and tail and the STFT window's partial coherence of late paths, in closed form (`expected_scms`).
- `proxies`: the two fast proxies from model SCMs, `score_pose` / `score_poses` / `proxy_of_positions`:
  ``"sinr"``, the speech-weighted narrow-band MVDR output SINR (rank-1 speech, a K x K solve per bin), and
  ``"sdr"``, the distortion-aware broadband SDR with the late reverberant speech modelled (a C x C solve).
- `rendered`: `RenderedObjective` and `rendered_si_sdr`, the SI-SDR of the oracle-mask MVDR on a short
  rendered utterance (about a second per pose and gradient on the CPU; a refinement, not a search).
- `optimiser`: `OptimiseConfig` and `optimise_pose`, Adam from several starts at once under joint-limit
  reparametrisation and squared-hinge clearance penalties; never returns an unsafe pose.
"""

from armear_jax.beamforming import predicted_distortion as predicted_distortion
from armear_jax.pose_optimisation.expected import (
    expected_scms as expected_scms,
    expected_sdr as expected_sdr,
    window_coherence as window_coherence,
)
from armear_jax.pose_optimisation.optimiser import (
    EXPECTED_CONFIG as EXPECTED_CONFIG,
    OPTIMISER_OBJECTIVES as OPTIMISER_OBJECTIVES,
    OptimiseConfig as OptimiseConfig,
    OptimisedPose as OptimisedPose,
    optimise_pose as optimise_pose,
)
from armear_jax.pose_optimisation.proxies import (
    OBJECTIVES as OBJECTIVES,
    proxy_of_positions as proxy_of_positions,
    score_pose as score_pose,
    score_poses as score_poses,
)
from armear_jax.pose_optimisation.rendered import (
    RenderedObjective as RenderedObjective,
    rendered_objective as rendered_objective,
    rendered_si_sdr as rendered_si_sdr,
    rendered_si_sdr_of_positions as rendered_si_sdr_of_positions,
)
from armear_jax.pose_optimisation.scene import (
    EXPECTED_BINS as EXPECTED_BINS,
    EXPECTED_ORDER as EXPECTED_ORDER,
    SCORE_FREQUENCIES as SCORE_FREQUENCIES,
    PoseScene as PoseScene,
    pose_scene as pose_scene,
    tail_power as tail_power,
)

# Private, kept importable from the package only because benchmarks/bench_pose.py times `O._penalty`; once it
# imports it from `armear_jax.pose_optimisation.optimiser`, drop this line.
from armear_jax.pose_optimisation.optimiser import _penalty as _penalty

__all__ = ["PoseScene", "pose_scene", "score_pose", "score_poses", "RenderedObjective", "rendered_objective",
           "rendered_si_sdr", "rendered_si_sdr_of_positions", "proxy_of_positions", "predicted_distortion",
           "OBJECTIVES", "OPTIMISER_OBJECTIVES", "OptimiseConfig", "OptimisedPose", "optimise_pose",
           "SCORE_FREQUENCIES", "EXPECTED_BINS", "EXPECTED_ORDER", "EXPECTED_CONFIG", "expected_scms",
           "expected_sdr", "window_coherence", "tail_power"]
