"""The collision scene: link–obstacle, link–other-arm and line-of-sight distances (coal, and the compiled
segment distances)."""

from robots.collision.collision_scene import CollisionScene, LinkDistances
from robots.collision.errors import CollisionSceneError, MeshLoadError, ShapeMismatchError, UnknownObstacleError
from robots.collision.obstacle import SceneObstacle, validated_pose, validated_poses

__all__ = [
    "CollisionScene",
    "CollisionSceneError",
    "LinkDistances",
    "MeshLoadError",
    "SceneObstacle",
    "ShapeMismatchError",
    "UnknownObstacleError",
    "validated_pose",
    "validated_poses",
]
