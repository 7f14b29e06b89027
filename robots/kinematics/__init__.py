"""The arms: FK, object Jacobians and the OPW closed-form IK (:class:`ArmModel`), the gripper and the cube's
grasps, the IK branches, the reach check."""

from robots.kinematics.arm_model import ArmModel, CapsuleSpec
from robots.kinematics.capsule_role import CapsuleRole
from robots.kinematics.cube_grasps import grasp_faces, grasp_name, grasp_table, object_grasps, pregrasp_pose
from robots.kinematics.gripper_state import GripperState
from robots.kinematics.ik_branch import approach_branches, measured_branches, on_branch
from robots.kinematics.ik_solution import IkSolution, OpwSolutions
from robots.kinematics.kinematics_errors import InvalidJointInputError, InvalidPoseError
from robots.kinematics.object_reach import object_reachable
from robots.kinematics.opw_parameters import OpwParameters
from robots.kinematics.parallel_gripper import GripperCapsule, gripper_capsules

__all__ = [
    "ArmModel",
    "CapsuleRole",
    "CapsuleSpec",
    "GripperCapsule",
    "GripperState",
    "IkSolution",
    "InvalidJointInputError",
    "InvalidPoseError",
    "OpwParameters",
    "OpwSolutions",
    "approach_branches",
    "grasp_faces",
    "grasp_name",
    "grasp_table",
    "gripper_capsules",
    "measured_branches",
    "object_grasps",
    "object_reachable",
    "on_branch",
    "pregrasp_pose",
]
