"""The arm: our Gen3 7-DoF model with 16 microphones, MJX forward kinematics, IK, safety checks.

Frames are the Gen3 ``base_link`` (z up, x forward); joint angles are radians ``[7]``.
"""

from armear_jax.arm.gen3 import gen3_mjcf as gen3_mjcf
from armear_jax.arm.ik import IkResult as IkResult
from armear_jax.arm.ik import IkStatus as IkStatus
from armear_jax.arm.ik import IkTarget as IkTarget
from armear_jax.arm.ik import solve_ik as solve_ik
from armear_jax.arm.kinematics import ArmFrames as ArmFrames
from armear_jax.arm.kinematics import ArmModel as ArmModel
from armear_jax.arm.kinematics import build_arm as build_arm
from armear_jax.arm.kinematics import forward_kinematics as forward_kinematics
from armear_jax.arm.kinematics import joint_limits as joint_limits
from armear_jax.arm.kinematics import mic_positions as mic_positions
from armear_jax.arm.kortex import kortex_degrees_to_radians as kortex_degrees_to_radians
from armear_jax.arm.kortex import kortex_euler_to_rotation as kortex_euler_to_rotation
from armear_jax.arm.kortex import kortex_to_pose as kortex_to_pose
from armear_jax.arm.kortex import pose_to_kortex as pose_to_kortex
from armear_jax.arm.kortex import radians_to_kortex_degrees as radians_to_kortex_degrees
from armear_jax.arm.kortex import rotation_to_kortex_euler as rotation_to_kortex_euler
from armear_jax.arm.listening import ListeningPlan as ListeningPlan
from armear_jax.arm.listening import ListeningStatus as ListeningStatus
from armear_jax.arm.listening import ListeningSpec as ListeningSpec
from armear_jax.arm.listening import listening_pose as listening_pose
from armear_jax.arm.listening import listening_target as listening_target
from armear_jax.arm.layout import MicLayout as MicLayout
from armear_jax.arm.layout import default_layout as default_layout
from armear_jax.arm.layout import load_layout as load_layout
from armear_jax.arm.poses import POSE_TOLERANCE_DEG as POSE_TOLERANCE_DEG
from armear_jax.arm.poses import load_pose_file as load_pose_file
from armear_jax.arm.poses import named_pose as named_pose
from armear_jax.arm.poses import named_poses as named_poses
from armear_jax.arm.poses import pose_from_json as pose_from_json
from armear_jax.arm.poses import pose_json as pose_json
from armear_jax.arm.poses import pose_reason as pose_reason
from armear_jax.arm.poses import save_pose_file as save_pose_file
from armear_jax.arm.safety import Environment as Environment
from armear_jax.arm.safety import Margins as Margins
from armear_jax.arm.safety import check_pose as check_pose
from armear_jax.arm.safety import check_trajectory as check_trajectory
from armear_jax.arm.safety import clearances as clearances
from armear_jax.arm.safety import plan_trajectory as plan_trajectory
from armear_jax.arm.safety import densify as densify
from armear_jax.arm.safety import min_duration as min_duration
from armear_jax.arm.safety import strictest_environments as strictest_environments
from armear_jax.arm.safety import strictest_margins as strictest_margins
from armear_jax.arm.safety import validate_start as validate_start
from armear_jax.arm.safety import validate_straight_line as validate_straight_line
from armear_jax.arm.safety import validate_trajectory as validate_trajectory
from armear_jax.arm.safety import validate_turns as validate_turns
from armear_jax.numerics import segment_distance as segment_distance
from armear_jax.arm.scene import build_scene as build_scene
from armear_jax.arm.scene import scene_assets as scene_assets
from armear_jax.arm.scene import scene_xml as scene_xml
