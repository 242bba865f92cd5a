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
- `selection`: `search_pose`, the expected-SDR search followed by `select_pose`, which renders the candidates
  (the paper's pose, every start's end, `perturbed_poses` around them) on a `selection_objective` and keeps
  the best: what `armear optimise-pose` does by default.
"""

from armear_jax.beamforming import predicted_distortion as predicted_distortion
from armear_jax.pose_optimisation.expected import expected_scms as expected_scms
from armear_jax.pose_optimisation.expected import expected_sdr as expected_sdr
from armear_jax.pose_optimisation.expected import window_coherence as window_coherence
from armear_jax.pose_optimisation.optimiser import EXPECTED_CONFIG as EXPECTED_CONFIG
from armear_jax.pose_optimisation.optimiser import (
    OPTIMISER_OBJECTIVES as OPTIMISER_OBJECTIVES,
)
from armear_jax.pose_optimisation.optimiser import OptimiseConfig as OptimiseConfig
from armear_jax.pose_optimisation.optimiser import OptimisedPose as OptimisedPose

# Private, kept importable from the package only because benchmarks/bench_pose.py times `O._penalty`; once it
# imports it from `armear_jax.pose_optimisation.optimiser`, drop this line.
from armear_jax.pose_optimisation.optimiser import _penalty as _penalty
from armear_jax.pose_optimisation.optimiser import optimise_pose as optimise_pose
from armear_jax.pose_optimisation.proxies import OBJECTIVES as OBJECTIVES
from armear_jax.pose_optimisation.proxies import (
    proxy_of_positions as proxy_of_positions,
)
from armear_jax.pose_optimisation.proxies import score_pose as score_pose
from armear_jax.pose_optimisation.proxies import score_poses as score_poses
from armear_jax.pose_optimisation.rendered import RenderedObjective as RenderedObjective
from armear_jax.pose_optimisation.rendered import (
    rendered_objective as rendered_objective,
)
from armear_jax.pose_optimisation.rendered import rendered_si_sdr as rendered_si_sdr
from armear_jax.pose_optimisation.rendered import (
    rendered_si_sdr_of_positions as rendered_si_sdr_of_positions,
)
from armear_jax.pose_optimisation.scene import EXPECTED_BINS as EXPECTED_BINS
from armear_jax.pose_optimisation.scene import EXPECTED_ORDER as EXPECTED_ORDER
from armear_jax.pose_optimisation.scene import SCORE_FREQUENCIES as SCORE_FREQUENCIES
from armear_jax.pose_optimisation.scene import PoseScene as PoseScene
from armear_jax.pose_optimisation.scene import pose_scene as pose_scene
from armear_jax.pose_optimisation.scene import tail_power as tail_power
from armear_jax.pose_optimisation.selection import (
    SEARCH_PERTURBATIONS as SEARCH_PERTURBATIONS,
)
from armear_jax.pose_optimisation.selection import SEARCH_SCALE_RAD as SEARCH_SCALE_RAD
from armear_jax.pose_optimisation.selection import SELECTION_DRAWS as SELECTION_DRAWS
from armear_jax.pose_optimisation.selection import (
    SELECTION_SECONDS as SELECTION_SECONDS,
)
from armear_jax.pose_optimisation.selection import SelectedPose as SelectedPose
from armear_jax.pose_optimisation.selection import perturbed_poses as perturbed_poses
from armear_jax.pose_optimisation.selection import search_pose as search_pose
from armear_jax.pose_optimisation.selection import select_pose as select_pose
from armear_jax.pose_optimisation.selection import (
    selection_objective as selection_objective,
)

__all__ = [
    "EXPECTED_BINS",
    "EXPECTED_CONFIG",
    "EXPECTED_ORDER",
    "OBJECTIVES",
    "OPTIMISER_OBJECTIVES",
    "SCORE_FREQUENCIES",
    "SEARCH_PERTURBATIONS",
    "SEARCH_SCALE_RAD",
    "SELECTION_DRAWS",
    "SELECTION_SECONDS",
    "OptimiseConfig",
    "OptimisedPose",
    "PoseScene",
    "RenderedObjective",
    "SelectedPose",
    "expected_scms",
    "expected_sdr",
    "optimise_pose",
    "perturbed_poses",
    "pose_scene",
    "predicted_distortion",
    "proxy_of_positions",
    "rendered_objective",
    "rendered_si_sdr",
    "rendered_si_sdr_of_positions",
    "score_pose",
    "score_poses",
    "search_pose",
    "select_pose",
    "selection_objective",
    "tail_power",
    "window_coherence",
]
