# The paper's Fig. 1: visual inspection of a cube in front of a camera by two RX60s.
# World frame: z up, the table top at z = 0; the camera on +x looks back along −x at the cube.
# The arms stand left and right of the camera's line of sight. Turning the cube about z brings the holding
# gripper into the camera's view after about a quarter turn: a sweep needs the other arm to take over.
name: inspection
description: >
  Two RX60s present a cube to a fixed camera. The camera's line of sight is an obstacle no link may enter;
  the Virtual Robot hands the cube over before the holding arm occludes it.
robots:
  - id: R1
    base: { position: [0.0, -0.6, 0.0], orientation: [0.70710678, 0.0, 0.0, 0.70710678] }  # faces +y
    home_q: [0.0, 0.3, 1.2, 0.0, 1.2, 0.0]
  - id: R2
    base: { position: [0.0, 0.6, 0.0], orientation: [0.70710678, 0.0, 0.0, -0.70710678] }  # faces −y
    home_q: [0.0, 0.3, 1.2, 0.0, 1.2, 0.0]
gripper:
  length: 0.14
  jaw_opening: 0.09
object:
  size: 0.06
  initial_pose: { position: [0.0, 0.0, 0.45], orientation: [1.0, 0.0, 0.0, 0.0] }
  initial_holder: R1
  pregrasp_standoff: 0.08
  # faces ±x also with the jaws turned 90° about their normal (grasps 6, 7): with the six fixed grasps a
  # z-turn stops at +29.5° / −119.5° (the ±x faces' open fingers enter the line of sight's margin); with these
  # 720° both ways (`vrobot feasibility inspection turn-z`, README "Grasps"). The other faces gain nothing at 90°.
  jaw_angles_deg: [0.0, 90.0]
  jaw_angle_faces: ["+x", "-x"]
obstacles:
  - kind: box
    name: table
    pose: { position: [0.0, 0.0, -0.03] }
    size: [1.6, 1.6, 0.05]
  - kind: cylinder
    name: camera_stand
    pose: { position: [0.85, 0.0, 0.2] }
    radius: 0.03
    length: 0.4
  - kind: box
    name: camera_body
    pose: { position: [0.88, 0.0, 0.45] }
    size: [0.1, 0.08, 0.08]
camera:
  name: camera
  pose: { position: [0.82, 0.0, 0.45], orientation: [0.70710678, 0.0, -0.70710678, 0.0] }  # +z looks along −x
  fov_deg: 40.0
  line_of_sight_radius: 0.045
  line_of_sight_clearance: 0.07
