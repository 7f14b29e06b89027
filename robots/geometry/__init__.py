"""SE(3) and quaternion maths (wxyz, batched numpy; the compiled forms in :mod:`.se3_compiled`)."""

from robots.geometry.se3 import (
    matrix_to_quat,
    pose_error,
    pose_inverse,
    pose_matrix,
    pose_to_position_quat,
    poses_differ,
    quat_angle_between,
    quat_conjugate,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_normalize,
    quat_to_matrix,
    translation,
)

__all__ = [
    "matrix_to_quat",
    "pose_error",
    "pose_inverse",
    "pose_matrix",
    "pose_to_position_quat",
    "poses_differ",
    "quat_angle_between",
    "quat_conjugate",
    "quat_exp",
    "quat_log",
    "quat_multiply",
    "quat_normalize",
    "quat_to_matrix",
    "translation",
]
