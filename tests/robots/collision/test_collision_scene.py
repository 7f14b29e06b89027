"""CollisionScene: link distances to coal obstacles, analytic obstacles, other arms and the line of sight."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pytest

from config.schema import (
    BoxObstacle,
    CameraConfig,
    CapsuleObstacle,
    CellConfig,
    CylinderObstacle,
    MeshObstacle,
    Obstacle,
    Pose,
    RobotConfig,
    SphereObstacle,
)
from robots.collision.collision_scene import CollisionScene
from robots.collision.errors import InvalidPoseError, ShapeMismatchError, UnknownObstacleError
from robots.geometry.se3 import pose_matrix, translation

CAMERA = CameraConfig(pose=Pose(position=(1.0, 0.0, 0.5)), line_of_sight_radius=0.05, line_of_sight_clearance=0.06)


def _cell(obstacles: list[Obstacle], camera: CameraConfig | None = None) -> CellConfig:
    return CellConfig(name="test", robots=[RobotConfig(id="R1")], obstacles=obstacles, camera=camera)


def _vertical(x: float, y: float, z0: float, z1: float) -> np.ndarray:
    return np.array([[x, y, z0], [x, y, z1]])


def _direct_coal(scene: CollisionScene, name: str, seg: np.ndarray, radius: float) -> float:
    """One plain coal query between a fresh capsule and the named obstacle."""
    axis = seg[1] - seg[0]
    length = float(np.linalg.norm(axis))
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = helper - helper.dot(z) * z
    x /= np.linalg.norm(x)
    tf = coal.Transform3s(np.column_stack([x, np.cross(z, x), z]), 0.5 * (seg[0] + seg[1]))
    o = scene.obstacle(name)
    return float(
        coal.distance(
            coal.Capsule(radius, length),
            tf,
            o.geometry,
            o.transform,
            coal.DistanceRequest(),
            coal.DistanceResult(),
        )
    )


def _write_ascii_stl_cube(path: Path, half: float) -> None:
    """A closed cube mesh of edge 2·half centred on the origin (12 triangles)."""
    v = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)])
    faces = [
        (0, 1, 3),
        (0, 3, 2),
        (4, 6, 7),
        (4, 7, 5),
        (0, 4, 5),
        (0, 5, 1),
        (2, 3, 7),
        (2, 7, 6),
        (0, 2, 6),
        (0, 6, 4),
        (1, 5, 7),
        (1, 7, 3),
    ]
    lines = ["solid cube"]
    for a, b, c in faces:
        n = np.cross(v[b] - v[a], v[c] - v[a])
        lines += [f"facet normal {n[0]} {n[1]} {n[2]}", " outer loop"]
        lines += [f"  vertex {p[0]} {p[1]} {p[2]}" for p in (v[a], v[b], v[c])]
        lines += [" endloop", "endfacet"]
    lines.append("endsolid cube")
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture
def mesh_path(tmp_path: Path) -> Path:
    p = tmp_path / "cube.stl"
    _write_ascii_stl_cube(p, 0.1)
    return p


@pytest.mark.parametrize("kind", ["box", "cylinder", "mesh"])
def test_coal_obstacles_equal_direct_coal_and_fall_as_a_capsule_approaches(kind: str, mesh_path: Path) -> None:
    pose = Pose(position=(0.5, 0.0, 0.3), orientation=(0.9238795, 0.0, 0.3826834, 0.0))
    obstacle: Obstacle
    if kind == "box":
        obstacle = BoxObstacle(name="thing", pose=pose, size=(0.2, 0.3, 0.1))
    elif kind == "cylinder":
        obstacle = CylinderObstacle(name="thing", pose=pose, radius=0.08, length=0.4)
    else:
        obstacle = MeshObstacle(name="thing", pose=pose, path=str(mesh_path))
    scene = CollisionScene(_cell([obstacle]))
    xs = np.linspace(-0.3, 0.25, 12)  # the capsule slides toward the obstacle along x
    S = np.stack([[_vertical(x, 0.02, 0.1, 0.5), _vertical(x, 0.3, 0.0, 0.2)] for x in xs])  # (12, 2, 2, 3)
    radii = np.array([0.04, 0.03])
    ld = scene.link_distances(S, radii)
    for i in range(len(xs)):
        for j in range(2):
            assert ld.distance[i, j] == pytest.approx(_direct_coal(scene, "thing", S[i, j], radii[j]), abs=1e-6)
            gap = np.linalg.norm(ld.point_on_link[i, j] - ld.point_on_obstacle[i, j])
            if ld.distance[i, j] > 0:
                assert gap == pytest.approx(ld.distance[i, j], abs=1e-6)
    d0 = ld.distance[:, 0]
    assert np.all(np.diff(d0[d0 > 0]) < 0), "distance must fall as the capsule approaches"
    assert d0[0] > 0.3
    assert (ld.nearest == "thing").all()


def test_box_penetration_is_negative_and_in_collision() -> None:
    scene = CollisionScene(_cell([BoxObstacle(name="table", pose=Pose(position=(0, 0, -0.05)), size=(2, 2, 0.1))]))
    S = np.array([[_vertical(0.0, 0.0, 0.03, 0.5)], [_vertical(0.0, 0.0, 0.2, 0.5)]])
    r = np.array([0.05])
    ld = scene.link_distances(S, r)
    assert ld.distance[0, 0] == pytest.approx(-0.02, abs=1e-6)
    assert ld.distance[1, 0] == pytest.approx(0.15, abs=1e-6)
    np.testing.assert_array_equal(scene.in_collision(S, r), [True, False])
    np.testing.assert_array_equal(scene.in_collision(S, r, margin=0.2), [True, True])
    np.testing.assert_allclose(scene.min_distance(S, r), [-0.02, 0.15], atol=1e-6)


def test_line_of_sight_blocks_a_link_crossing_it_but_not_one_beside_it_nor_the_holding_fingers() -> None:
    scene = CollisionScene(_cell([], camera=CAMERA))
    T_world_object = translation(0.3, 0.0, 0.5)  # camera at x = 1 looks along −x at the object
    crossing = np.array([[0.6, -0.2, 0.5], [0.6, 0.2, 0.5]])
    beside = np.array([[0.6, 0.15, 0.3], [0.6, 0.15, 0.7]])
    finger = np.array([[0.33, 0.0, 0.55], [0.33, 0.0, 0.51]])  # touches the object, inside the clearance cap?
    S = np.stack([crossing, beside, finger])[None]  # (1, 3, 2, 3)
    r = np.array([0.03, 0.03, 0.006])
    ld = scene.link_distances(S, r, T_world_object=T_world_object)
    assert ld.distance[0, 0] < 0
    assert ld.distance[0, 1] == pytest.approx(0.15 - 0.03 - 0.05)
    assert ld.nearest[0, 0] == "camera:line_of_sight"
    assert ld.distance[0, 2] < 0  # the finger enters the capsule's end cap near the object ...
    ld_ex = scene.link_distances(S, r, T_world_object=T_world_object, exclude_links_from_los=[2])
    assert np.isinf(ld_ex.distance[0, 2])  # ... unless it is excluded as the holding gripper's finger
    assert ld_ex.nearest[0, 2] == ""
    assert ld_ex.distance[0, 0] == ld.distance[0, 0]


def test_line_of_sight_follows_the_object_and_needs_its_pose() -> None:
    scene = CollisionScene(_cell([], camera=CAMERA))
    link = np.array([[[0.6, -0.2, 0.5], [0.6, 0.2, 0.5]]])[None]
    r = np.array([0.03])
    with pytest.raises(ValueError, match="T_world_object"):
        scene.link_distances(link, r)
    assert np.isinf(scene.link_distances(link, r, include_line_of_sight=False).distance).all()
    moved = scene.link_distances(link, r, T_world_object=translation(0.3, 1.0, 0.5)).distance[0, 0]
    assert moved > 0  # the object moved aside: the line of sight no longer crosses the link
    per_config = np.stack([translation(0.3, 0.0, 0.5), translation(0.3, 1.0, 0.5)])
    ld = scene.link_distances(np.concatenate([link, link]), r, T_world_object=per_config)
    assert ld.distance[0, 0] < 0 < ld.distance[1, 0]
    assert ld.distance[1, 0] == pytest.approx(moved)


def test_field_of_view() -> None:
    cam = CameraConfig(
        pose=Pose(position=(1.0, 0.0, 0.5), orientation=(0.7071068, 0.0, -0.7071068, 0.0)), fov_deg=40
    )
    scene = CollisionScene(_cell([], camera=cam))  # +z of the camera points along world −x
    assert scene.object_in_view(translation(0.3, 0.0, 0.5))
    assert scene.object_in_view(translation(0.3, 0.2, 0.5))  # 16° off axis
    assert not scene.object_in_view(translation(0.3, 0.4, 0.5))  # 30° off axis
    assert not scene.object_in_view(translation(1.5, 0.0, 0.5))  # behind the camera


def test_other_arm_capsules_and_nearest_names() -> None:
    scene = CollisionScene(
        _cell(
            [
                SphereObstacle(name="ball", pose=Pose(position=(0.0, 0.0, 1.0)), radius=0.1),
                CapsuleObstacle(name="post", pose=Pose(position=(1.0, 0.0, 0.5)), radius=0.05, length=1.0),
                BoxObstacle(name="table", pose=Pose(position=(0.0, 0.0, -0.05)), size=(3, 3, 0.1)),
            ]
        )
    )
    links = np.array(
        [
            [
                _vertical(0.0, 0.0, 0.5, 0.8),  # 0.2 below the ball
                _vertical(0.8, 0.0, 0.4, 0.6),  # beside the post
                _vertical(0.5, 0.5, 0.05, 0.3),  # just above the table
                _vertical(0.5, -0.5, 0.5, 0.7),
            ]
        ]
    )  # next to the other arm
    r = np.full(4, 0.02)
    other = (
        np.array([_vertical(0.5, -0.6, 0.5, 0.7), _vertical(2.0, 2.0, 0.5, 0.7)]),
        np.array([0.04, 0.04]),
    )
    ld = scene.link_distances(links, r, others={"R2": other})
    assert ld.nearest.tolist() == [["ball", "post", "table", "R2"]]
    np.testing.assert_allclose(ld.distance[0], [0.2 - 0.12, 0.2 - 0.07, 0.03, 0.1 - 0.06], atol=1e-6)
    np.testing.assert_allclose(ld.point_on_obstacle[0, 0], [0.0, 0.0, 0.9], atol=1e-9)
    # parallel axes: any point of the overlap is a witness; it is on the link's surface facing R2
    np.testing.assert_allclose(ld.point_on_link[0, 3, :2], [0.5, -0.52], atol=1e-9)
    assert 0.5 <= ld.point_on_link[0, 3, 2] <= 0.7
    # per-configuration other-arm capsules (n, c2, 2, 3) and the sequence form's names
    ld2 = scene.link_distances(links, r, others=[(other[0][None], other[1])])
    assert ld2.nearest[0, 3] == "other_0"
    assert ld2.distance[0, 3] == pytest.approx(ld.distance[0, 3])


def test_moving_an_obstacle_changes_the_distance_and_bad_moves_change_nothing() -> None:
    scene = CollisionScene(
        _cell(
            [
                BoxObstacle(name="crate", pose=Pose(position=(1.0, 0.0, 0.5)), size=(0.2, 0.2, 0.2)),
                SphereObstacle(name="ball", pose=Pose(position=(-1.0, 0.0, 0.5)), radius=0.1),
            ]
        )
    )
    S = np.array([[_vertical(0.0, 0.0, 0.3, 0.7)]])
    r = np.array([0.05])
    before = scene.link_distances(S, r)
    assert before.distance[0, 0] == pytest.approx(0.85, abs=1e-6)
    scene.set_obstacle_pose("crate", translation(0.4, 0.0, 0.5))
    assert scene.link_distances(S, r).distance[0, 0] == pytest.approx(0.25, abs=1e-6)
    scene.set_obstacle_pose("ball", translation(-0.2, 0.0, 0.5))
    after = scene.link_distances(S, r)
    assert after.distance[0, 0] == pytest.approx(0.05)
    assert after.nearest[0, 0] == "ball"
    with pytest.raises(UnknownObstacleError):
        scene.set_obstacle_pose("nope", np.eye(4))
    bad = np.eye(4)
    bad[:3, :3] *= 2.0
    for T in (bad, np.full((4, 4), np.nan), np.eye(3)):
        with pytest.raises(InvalidPoseError):
            scene.set_obstacle_pose("ball", T)
    assert scene.link_distances(S, r).distance[0, 0] == pytest.approx(0.05)
    np.testing.assert_allclose(scene.obstacle("ball").T_world_obstacle, translation(-0.2, 0.0, 0.5))


def test_rotated_capsule_obstacle_matches_coal() -> None:
    pose = Pose(position=(0.3, 0.2, 0.4), orientation=(0.8, 0.2, -0.3, 0.4))
    scene = CollisionScene(_cell([CapsuleObstacle(name="arm", pose=pose, radius=0.05, length=0.3)]))
    rng = np.random.default_rng(3)
    S = rng.uniform(-0.2, 0.8, size=(30, 1, 2, 3))
    ld = scene.link_distances(S, np.array([0.03]))
    for i in range(30):
        d = _direct_coal(scene, "arm", S[i, 0], 0.03)
        if d > 0:
            assert ld.distance[i, 0] == pytest.approx(d, abs=1e-6)
    T = pose_matrix(pose.position, pose.orientation)
    axis_local = np.array([[0.0, 0.0, -0.15], [0.0, 0.0, 0.15]])
    seg = scene.obstacle("arm").segment_world
    assert seg is not None
    np.testing.assert_allclose(seg, axis_local @ T[:3, :3].T + T[:3, 3])


def test_bad_inputs_are_refused(tmp_path: Path) -> None:
    scene = CollisionScene(_cell([SphereObstacle(name="ball", radius=0.1)]))
    with pytest.raises(ShapeMismatchError):
        scene.link_distances(np.zeros((2, 3, 2, 3)), np.zeros(2))
    with pytest.raises(ShapeMismatchError):
        scene.link_distances(np.zeros((3, 2, 3)), np.zeros(3))
    with pytest.raises(ShapeMismatchError):
        scene.link_distances(
            np.zeros((2, 1, 2, 3)), np.ones(1), others={"R2": (np.zeros((3, 4, 2, 3)), np.ones(4))}
        )
    with pytest.raises(ValueError, match="finite"):
        scene.link_distances(np.full((1, 1, 2, 3), np.nan), np.ones(1))
    from robots.collision.errors import MeshLoadError

    with pytest.raises(MeshLoadError):
        CollisionScene(_cell([MeshObstacle(name="m", path=str(tmp_path / "missing.stl"))]))


@pytest.mark.parametrize("kind", ["box", "cylinder"])
def test_random_capsules_around_a_rotated_obstacle_equal_direct_coal(kind: str) -> None:
    """Face regions (answered without coal for a box), edges, corners and penetrations, lengths varying."""
    pose = Pose(position=(0.2, -0.1, 0.4), orientation=(0.8, 0.2, -0.3, 0.4))
    obstacle: Obstacle = (
        BoxObstacle(name="thing", pose=pose, size=(0.4, 0.3, 0.2))
        if kind == "box"
        else CylinderObstacle(name="thing", pose=pose, radius=0.15, length=0.3)
    )
    scene = CollisionScene(_cell([obstacle]))
    rng = np.random.default_rng(11)
    centres = rng.uniform(-0.6, 0.6, size=(40, 3, 1, 3)) + np.array([0.2, -0.1, 0.4])
    axes = rng.normal(size=(40, 3, 1, 3)) * rng.uniform(0.0, 0.3, size=(40, 3, 1, 1))
    S = np.concatenate([centres - axes, centres + axes], axis=2)  # (40, 3, 2, 3)
    radii = np.array([0.05, 0.02, 0.1])
    ld = scene.link_distances(S, radii)
    n_pen = 0
    for i in range(40):
        for j in range(3):
            d = _direct_coal(scene, "thing", S[i, j], radii[j])
            assert ld.distance[i, j] == pytest.approx(d, abs=1e-6)
            n_pen += d < 0
            if d > 0:
                gap = np.linalg.norm(ld.point_on_link[i, j] - ld.point_on_obstacle[i, j])
                assert gap == pytest.approx(d, abs=1e-6)
    assert 0 < n_pen < 100  # both separated and penetrating cases were exercised


def test_nearest_is_right_when_a_far_coal_obstacle_is_skipped() -> None:
    scene = CollisionScene(
        _cell(
            [
                BoxObstacle(name="table", pose=Pose(position=(0.0, 0.0, -0.05)), size=(3, 3, 0.1)),
                SphereObstacle(name="lamp", pose=Pose(position=(0.0, 0.0, 1.2)), radius=0.1),
                CylinderObstacle(name="pipe", pose=Pose(position=(0.5, 0.0, 1.0)), radius=0.05, length=2.0),
            ]
        )
    )
    lamp_side, table_side = _vertical(0.0, 0.0, 0.9, 1.0), _vertical(0.0, 0.0, 0.1, 0.2)
    S = np.array([[lamp_side, table_side, _vertical(0.4, 0.0, 0.5, 0.6)]])
    ld = scene.link_distances(S, np.full(3, 0.02))
    assert ld.nearest.tolist() == [["lamp", "table", "pipe"]]
    np.testing.assert_allclose(ld.distance[0], [0.08, 0.08, 0.03], atol=1e-6)
    np.testing.assert_allclose(ld.point_on_obstacle[0, 1], [0.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(ld.point_on_link[0, 1], [0.0, 0.0, 0.08], atol=1e-9)
