<?xml version="1.0"?>
<!-- Staubli RX60 (standard arm, RX60B family), written from the manual D28045004E 02/2008, §2.5 and fig. 2.3.
     Zero pose straight up; joint axes z, y, y, z, y, z; flange at (0, 0.049, 1.006) m at zero.
     Position limits [rad]: the paper's table (in this URDF's zero) intersected with the manual's ranges.
     Velocity limits [rad/s]: the manual's nominal speeds 287, 287, 319, 410, 320, 700 deg/s.
     COLLISION GEOMETRY: each <cylinder> under <collision> is a CAPSULE of that radius whose cylindrical part
     has that length (hemispherical caps added at both ends). Standard URDF has no capsule element and
     urdfdom rejects <capsule>, so robots.kinematics.arm_model builds coal.Capsule(radius, length) from it.
     Visual geometry is the same primitives. -->
<robot name="rx60">
  <link name="base_link">
    <!-- base housing, Ø200 column up to the shoulder -->
    <visual>
      <origin xyz="0 0 0.17" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.14"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.17" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.14"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <!-- shoulder housing Ø230 around axis 2 -->
    <visual>
      <origin xyz="0 0 0.341" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.115" length="0.05"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.341" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.115" length="0.05"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <!-- upper arm, ~160 mm wide, axis 2 to axis 3 -->
    <visual>
      <origin xyz="0 0.049 0.145" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.29"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0.049 0.145" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.29"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <!-- elbow housing Ø226 -->
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.113" length="0.001"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.113" length="0.001"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <!-- forearm tapering to the wrist -->
    <visual>
      <origin xyz="0 0 0.19" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.12"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.19" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.12"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <!-- wrist Ø118 around axis 5 -->
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.059" length="0.04"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.059" length="0.04"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <!-- flange Ø40 -->
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.001"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.001"/></geometry>
    </collision>
  </link>
  <link name="flange"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7925" upper="2.7925" velocity="5.0091" effort="100"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0 0.341" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2" upper="2.2" velocity="5.0091" effort="100"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0 0.049 0.29" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.3475" upper="2.3292" velocity="5.5676" effort="100"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" velocity="7.1558" effort="100"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0 0 0.31" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.9" upper="2.1" velocity="5.5851" effort="100"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 0 0.065" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" velocity="12.2173" effort="100"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="link_6"/><child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
