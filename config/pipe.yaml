# The paper's Fig. 2: a trajectory around a horizontal pipe (wrapping it with tape).
# World frame: z up, floor at z = 0. The pipe runs along x at 0.55 m height between the two arms; each arm
# can reach only its own side of the pipe and the arcs above and below it: going around needs both arms.
name: pipe
description: >
  Two RX60s on opposite sides of a horizontal pipe. The operator circles the object around the pipe; the
  pipe is an insuperable obstacle for either arm alone.
robots:
  - id: R1
    base: { position: [0.0, -0.55, 0.0], orientation: [0.70710678, 0.0, 0.0, 0.70710678] }  # faces +y
    home_q: [0.0, 0.3, 1.2, 0.0, 1.2, 0.0]
  - id: R2
    base: { position: [0.0, 0.55, 0.0], orientation: [0.70710678, 0.0, 0.0, -0.70710678] }  # faces −y
    home_q: [0.0, 0.3, 1.2, 0.0, 1.2, 0.0]
gripper:
  length: 0.14
  jaw_opening: 0.09
object:
  size: 0.06
  initial_pose: { position: [0.0, -0.22, 0.55], orientation: [1.0, 0.0, 0.0, 0.0] }
  initial_holder: R1
  pregrasp_standoff: 0.08
obstacles:
  - kind: cylinder
    name: pipe
    pose: { position: [0.0, 0.0, 0.55], orientation: [0.70710678, 0.0, 0.70710678, 0.0] }  # axis along x
    radius: 0.05
    length: 1.4
  - kind: box
    name: floor
    pose: { position: [0.0, 0.0, -0.03] }
    size: [2.0, 2.0, 0.05]
