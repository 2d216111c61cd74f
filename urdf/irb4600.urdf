<?xml version="1.0"?>
<!--
  IRB-4600-40/2.55-like arm for rbs-hsd (6 revolute joints, a gripper, a tool frame).
  SI units (m, kg, kg m^2, rad, rad/s). Sources (see docs/robot.md):
   - Kinematics, frames, joint ranges and speed limits: S1 = ros-industrial/abb_experimental,
     abb_irb4600_support/urdf/irb4600_40_255_macro.xacro (limits from ABB product
     specification 3HAC032885-001 Rev Z) [URDF/ABB]. All link frames are parallel to
     base_link at q = 0 (all joint rpy = 0).
   - Link masses, centres of mass and inertias: ESTIMATES [EST] made for this project
     (reference section 3): collision-mesh volumes of S1 at uniform density, mass split
     adjusted by judgement; arm total 435 kg (ABB data-sheet figure as commonly quoted).
     ABB publishes no inertial data. Off-diagonal entries are URDF tensor entries
     (ixy = -integral x y dm), at the COM, in the link frame.
   - Effort limits: none published (S1 writes 0); written as 0 here.
   - Gripper: a fixed link of its own, 15 kg [ASSUMPTION], a solid box 0.20 x 0.20 x 0.16 m
     whose COM is 0.08 m along tool0 z. With it the robot weighs 450 kg, the paper's figure
     (Sec. 2.1). The brick is the payload, attached at the frame "tool" (0.16 m along
     tool0 z, the TCP between the fingers); gripper + payload must stay within the rated
     40 kg handling capacity [ABB], so the payload is at most 25 kg.
  This file is committed; robot/urdf_check.py validates it.
-->
<robot name="irb4600_40_255">
  <link name="base_link">
    <!-- [EST] 90 kg -->
    <inertial>
      <origin xyz="-0.095 0.000 0.088" rpy="0 0 0"/>
      <mass value="90"/>
      <inertia ixx="1.453" iyy="2.632" izz="3.602" ixy="0.004" ixz="0.172" iyz="0.007"/>
    </inertial>
  </link>
  <link name="link_1">
    <!-- [EST] 155 kg: axis-1/2 gearboxes, motors, balancing unit -->
    <inertial>
      <origin xyz="0.070 0.039 -0.083" rpy="0 0 0"/>
      <mass value="155"/>
      <inertia ixx="4.535" iyy="5.308" izz="4.725" ixy="-0.379" ixz="-0.643" iyz="-0.347"/>
    </inertial>
  </link>
  <link name="link_2">
    <!-- [EST] 55 kg: hollow lower-arm casting, COM offset to y = -0.175 m -->
    <inertial>
      <origin xyz="0.001 -0.175 0.487" rpy="0 0 0"/>
      <mass value="55"/>
      <inertia ixx="6.422" iyy="6.490" izz="0.376" ixy="0.001" ixz="-0.001" iyz="0.224"/>
    </inertial>
  </link>
  <link name="link_3">
    <!-- [EST] 83 kg: elbow gearbox and wrist motors -->
    <inertial>
      <origin xyz="0.055 0.046 0.111" rpy="0 0 0"/>
      <mass value="83"/>
      <inertia ixx="1.913" iyy="2.387" izz="2.082" ixy="0.097" ixz="-0.125" iyz="-0.043"/>
    </inertial>
  </link>
  <link name="link_4">
    <!-- [EST] 42 kg: upper-arm tube -->
    <inertial>
      <origin xyz="0.885 -0.002 0.000" rpy="0 0 0"/>
      <mass value="42"/>
      <inertia ixx="0.226" iyy="3.575" izz="3.605" ixy="0.011" ixz="0.000" iyz="0.000"/>
    </inertial>
  </link>
  <link name="link_5">
    <!-- [EST] 8 kg: wrist -->
    <inertial>
      <origin xyz="0.000 -0.003 0.000" rpy="0 0 0"/>
      <mass value="8"/>
      <inertia ixx="0.020" iyy="0.022" izz="0.020" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link_6">
    <!-- [EST] 2 kg: tool flange -->
    <inertial>
      <origin xyz="-0.026 0.000 0.000" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.003" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="flange"/>
  <link name="tool0"/>
  <link name="gripper">
    <!-- [ASSUMPTION] 15 kg solid box 0.20 x 0.20 x 0.16 m (z along tool0 z), COM 0.08 m out:
         ixx = iyy = m (0.20^2 + 0.16^2) / 12 = 0.082, izz = m (0.20^2 + 0.20^2) / 12 = 0.100 -->
    <inertial>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <mass value="15"/>
      <inertia ixx="0.082" iyy="0.082" izz="0.100" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="tool"/>
  <link name="base"/>

  <!-- Joint origins, axes, ranges (rad) and speeds (rad/s): S1 [URDF/ABB] -->
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.495" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="0" velocity="3.0543"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.175 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="2.6180" effort="0" velocity="3.0543"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 1.095" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="1.3090" effort="0" velocity="3.0543"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.175" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.9813" upper="6.9813" effort="0" velocity="4.3633"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="1.270 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.1817" upper="2.0944" effort="0" velocity="4.3633"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.135 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.9813" upper="6.9813" effort="0" velocity="6.2832"/>
  </joint>
  <joint name="joint_6-flange" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="link_6-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <joint name="tool0-gripper" type="fixed">
    <parent link="tool0"/>
    <child link="gripper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="gripper-tool" type="fixed">
    <!-- [ASSUMPTION] TCP 0.16 m along tool0 z -->
    <parent link="gripper"/>
    <child link="tool"/>
    <origin xyz="0 0 0.16" rpy="0 0 0"/>
  </joint>
  <joint name="base_link-base" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
