"""`KortexArm`: the real Gen3 behind the pipeline's `ArmBackend` (docs/gen3.md §5): a `KortexMotion` (checked
moves over a `KortexSession`) plus Kinova's forward and inverse kinematics next to ours and the vision
intrinsics. Units: Kortex speaks degrees (measured joint angles in [0, 360)); this class speaks radians
``[7]`` in the library's convention (`armear_jax.arm.kortex`).
"""

from __future__ import annotations

import numpy as np

from armear_jax.arm.kortex import kortex_degrees_to_radians, kortex_to_pose, pose_to_kortex, radians_to_kortex_degrees
from armear_jax.arm.safety import Environment, Margins
from hardware.kortex.errors import KortexError
from hardware.kortex.motion import KortexMotion
from hardware.kortex.session import DEFAULT_IP, NUM_JOINTS, TCP_PORT, Credentials, KortexApi
from hardware.kortex.settings import KortexSettings

__all__ = ["KortexArm"]


class KortexArm(KortexMotion):
    """The Gen3 over the Kortex API; satisfies `armear_jax.pipeline.ArmBackend`.

    Args:
      ip, port: the arm (default 192.168.1.10:10000).
      credentials: `Credentials`, or None to `load_credentials()` at connect time.
      model: the `ArmModel` every motion is checked against (default `build_arm()`, built on first use).
      environment, margins: what `check_pose` / `check_trajectory` use at least (a move may pass stricter ones).
      settings: `KortexSettings`.
      api: a `KortexApi` (default: import kortex_api at connect time).

    Use as a context manager: ``with KortexArm() as arm: arm.move(*plan_trajectory(arm.joint_angles(), q))``.
    """

    def __init__(self, ip: str = DEFAULT_IP, port: int = TCP_PORT, credentials: Credentials | None = None,
                 model=None, environment: Environment = Environment(), margins: Margins = Margins(),
                 settings: KortexSettings = KortexSettings(), api: KortexApi | None = None):
        super().__init__(ip, port, credentials, settings, api)
        self.environment, self.margins, self._model = environment, margins, model

    @property
    def model(self):
        if self._model is None:
            from armear_jax.arm.kinematics import build_arm

            self._model = build_arm()
        return self._model

    def _joint_angles_message(self, q):
        message = self.api.Base_pb2.JointAngles()
        for i, value in enumerate(radians_to_kortex_degrees(_as_q(q, "q"))):
            angle = message.joint_angles.add()
            angle.joint_identifier, angle.value = i, float(value)
        return message

    def kinova_forward_kinematics(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Kinova's ComputeForwardKinematics at `q` ``[7]`` rad -> tool (position ``[3]`` m, rotation ``[3, 3]``).
        The tool pose includes the arm's configured tool_transform."""
        base = self._require_connection()
        pose = self._rpc("ComputeForwardKinematics", base.ComputeForwardKinematics, self._joint_angles_message(q))
        return kortex_to_pose({k: float(getattr(pose, k)) for k in ("x", "y", "z", "theta_x", "theta_y", "theta_z")})

    def kinova_inverse_kinematics(self, position, rotation, guess) -> np.ndarray:
        """Kinova's ComputeInverseKinematics: tool pose (``[3]`` m, ``[3, 3]``) near `guess` ``[7]`` rad
        -> q ``[7]`` rad."""
        base = self._require_connection()
        data = self.api.Base_pb2.IKData()
        for key, value in pose_to_kortex(position, rotation).items():
            setattr(data.cartesian_pose, key, float(value))
        for i, value in enumerate(radians_to_kortex_degrees(_as_q(guess, "guess"))):
            angle = data.guess.joint_angles.add()
            angle.joint_identifier, angle.value = i, float(value)
        result = self._rpc("ComputeInverseKinematics", base.ComputeInverseKinematics, data)
        degrees = [a.value for a in sorted(result.joint_angles, key=lambda a: a.joint_identifier)]
        return kortex_degrees_to_radians(degrees)

    def forward_kinematics(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Our FK (`armear_jax.arm.forward_kinematics`): end_effector_link (position ``[3]``, rotation ``[3, 3]``)."""
        import jax.numpy as jnp

        from armear_jax.arm.kinematics import forward_kinematics

        frames = forward_kinematics(self.model, jnp.asarray(_as_q(q, "q"), self.model.chain.body_pos.dtype))
        return np.asarray(frames.end_effector_position, float), np.asarray(frames.end_effector_rotation, float)

    def inverse_kinematics(self, position, rotation, guess) -> np.ndarray:
        """Our IK (`armear_jax.arm.solve_ik`, full orientation, one start at `guess` ``[7]``) -> q ``[7]`` rad;
        `KortexError` if it does not converge."""
        import jax.numpy as jnp

        from armear_jax.arm.ik import IkStatus, IkTarget, solve_ik

        dtype = self.model.chain.body_pos.dtype
        result = solve_ik(self.model, IkTarget(jnp.asarray(position, dtype), jnp.asarray(rotation, dtype)),
                          jnp.asarray(_as_q(guess, "guess"), dtype)[None])
        if int(result.status) != IkStatus.SUCCESS:
            raise KortexError(f"our IK did not converge ({IkStatus(int(result.status)).name}, "
                              f"{float(result.position_error) * 1000:.1f} mm off).")
        return np.asarray(result.q, float)

    def fk_discrepancy(self, q=None) -> dict[str, float]:
        """Kinova's tool pose against our end_effector_link at `q` (default: the measured angles):
        ``{"position_m", "rotation_deg"}``. Near zero with no tool_transform set; check it first."""
        q = self.joint_angles() if q is None else _as_q(q, "q")
        (p_kinova, r_kinova), (p_ours, r_ours) = self.kinova_forward_kinematics(q), self.forward_kinematics(q)
        cos = np.clip((np.trace(r_kinova.T @ r_ours) - 1) / 2, -1.0, 1.0)
        return {"position_m": float(np.linalg.norm(p_kinova - p_ours)),
                "rotation_deg": float(np.degrees(np.arccos(cos)))}

    def vision_intrinsics(self):
        """(colour, depth `Intrinsics`, depth units in m) from the vision module's VisionConfig service
        (`hardware.vision_streams.read_intrinsics`; reads only)."""
        from hardware.vision_streams import read_intrinsics

        self._require_connection()
        return self._rpc("reading the vision intrinsics (VisionConfig)", read_intrinsics, self.api, self._router)


def _as_q(q, name: str) -> np.ndarray:
    q = np.asarray(q, float)
    if q.shape != (NUM_JOINTS,) or not np.all(np.isfinite(q)):
        raise ValueError(f"`{name}` must be [7] finite joint angles in radians; got shape {q.shape}.")
    return q
