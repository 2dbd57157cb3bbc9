<?xml version="1.0"?>
<!--
  Sawyer 7-DOF arm (Rethink Robotics), case study 1 (heavy lifting).

  Written for this project from the numbers in the project's robot fact sheet
  (reference robots.md: joint/link tables taken from the Rethink Sawyer description,
  link masses agreeing with the paper's Table 1, efforts with its max torques).
  Numbers are used literally as tabulated (e.g. right_j6 yaw 3.1416, right_hand
  yaw 1.570796, +-1.57079632679 elsewhere), not replaced by exact pi.

  Conventions: URDF origin rpy = fixed-axis roll-pitch-yaw, R = Rz(yaw) Ry(pitch) Rx(roll);
  all arm joints revolute about their local z axis. Inertial origins are the link COMs
  (rpy 0), inertia about the COM in the link frame. Damping/friction are the per-joint
  values of the Gazebo model.

  Omitted: the head (1.5795 kg, hanging on right_l0 in the full description) - the case
  study does not need it; visuals, collision meshes and grippers.
  right_hand is a massless frame on a fixed joint (tip / end-effector frame).
-->
<robot name="sawyer">

  <link name="right_arm_base_link">
    <inertial>
      <origin xyz="-0.0006241 -2.8025E-05 0.065404" rpy="0 0 0"/>
      <mass value="2.0687"/>
      <inertia ixx="0.0067599" ixy="-4.2024E-05" ixz="-6.1904E-07" iyy="0.0067877" iyz="1.5888E-05" izz="0.0074031"/>
    </inertial>
  </link>

  <link name="right_l0">
    <inertial>
      <origin xyz="0.024366 0.010969 0.14363" rpy="0 0 0"/>
      <mass value="5.3213"/>
      <inertia ixx="0.053314" ixy="0.0047093" ixz="0.011734" iyy="0.057902" iyz="0.0080179" izz="0.023659"/>
    </inertial>
  </link>

  <link name="right_l1">
    <inertial>
      <origin xyz="-0.0030849 -0.026811 0.092521" rpy="0 0 0"/>
      <mass value="4.505"/>
      <inertia ixx="0.022398" ixy="-0.00023986" ixz="-0.00029362" iyy="0.014613" iyz="-0.0060875" izz="0.017295"/>
    </inertial>
  </link>

  <link name="right_l2">
    <inertial>
      <origin xyz="-0.00016044 -0.014967 0.13582" rpy="0 0 0"/>
      <mass value="1.745"/>
      <inertia ixx="0.025506" ixy="4.4101E-06" ixz="1.4955E-05" iyy="0.0253" iyz="-0.0033204" izz="0.0034179"/>
    </inertial>
  </link>

  <link name="right_l3">
    <inertial>
      <origin xyz="-0.0048135 -0.0281 -0.084154" rpy="0 0 0"/>
      <mass value="2.5097"/>
      <inertia ixx="0.01016" ixy="-9.7452E-06" ixz="0.00026624" iyy="0.0065685" iyz="0.0030316" izz="0.0069078"/>
    </inertial>
  </link>

  <link name="right_l4">
    <inertial>
      <origin xyz="-0.0018844 0.0069001 0.1341" rpy="0 0 0"/>
      <mass value="1.1136"/>
      <inertia ixx="0.013557" ixy="1.8109E-05" ixz="0.00013523" iyy="0.013555" iyz="0.0010561" izz="0.0013658"/>
    </inertial>
  </link>

  <link name="right_l5">
    <inertial>
      <origin xyz="0.0061133 -0.023697 0.076416" rpy="0 0 0"/>
      <mass value="1.5625"/>
      <inertia ixx="0.0047328" ixy="0.00011526" ixz="4.6269E-05" iyy="0.0029676" iyz="-0.0011557" izz="0.0031762"/>
    </inertial>
  </link>

  <link name="right_l6">
    <inertial>
      <origin xyz="-8.0726E-06 0.0085838 -0.0049566" rpy="0 0 0"/>
      <mass value="0.3292"/>
      <inertia ixx="0.00031105" ixy="1.4771E-06" ixz="-3.7074E-07" iyy="0.00021549" iyz="-8.4533E-06" izz="0.00035976"/>
    </inertial>
  </link>

  <!-- massless tip frame, no inertial -->
  <link name="right_hand"/>

  <joint name="right_j0" type="revolute">
    <parent link="right_arm_base_link"/>
    <child link="right_l0"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0503" upper="3.0503" velocity="1.74" effort="80"/>
    <dynamics damping="10" friction="5"/>
  </joint>

  <joint name="right_j1" type="revolute">
    <parent link="right_l0"/>
    <child link="right_l1"/>
    <origin xyz="0.081 0.05 0.237" rpy="-1.57079632679 1.57079632679 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.8095" upper="2.2736" velocity="1.328" effort="80"/>
    <dynamics damping="5" friction="2"/>
  </joint>

  <joint name="right_j2" type="revolute">
    <parent link="right_l1"/>
    <child link="right_l2"/>
    <origin xyz="0 -0.14 0.1425" rpy="1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0426" upper="3.0426" velocity="1.957" effort="40"/>
    <dynamics damping="5" friction="2"/>
  </joint>

  <joint name="right_j3" type="revolute">
    <parent link="right_l2"/>
    <child link="right_l3"/>
    <origin xyz="0 -0.042 0.26" rpy="-1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0439" upper="3.0439" velocity="1.957" effort="40"/>
    <dynamics damping="1" friction="0.5"/>
  </joint>

  <joint name="right_j4" type="revolute">
    <parent link="right_l3"/>
    <child link="right_l4"/>
    <origin xyz="0 -0.125 -0.1265" rpy="1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9761" upper="2.9761" velocity="3.485" effort="9"/>
    <dynamics damping="2" friction="1"/>
  </joint>

  <joint name="right_j5" type="revolute">
    <parent link="right_l4"/>
    <child link="right_l5"/>
    <origin xyz="0 0.031 0.275" rpy="-1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9761" upper="2.9761" velocity="3.485" effort="9"/>
    <dynamics damping="1" friction="0.5"/>
  </joint>

  <joint name="right_j6" type="revolute">
    <parent link="right_l5"/>
    <child link="right_l6"/>
    <origin xyz="0 -0.11 0.1053" rpy="-1.57079632679 -0.17453 3.1416"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.7124" upper="4.7124" velocity="4.545" effort="9"/>
    <dynamics damping="1" friction="0.5"/>
  </joint>

  <joint name="right_hand" type="fixed">
    <parent link="right_l6"/>
    <child link="right_hand"/>
    <origin xyz="0 0 0.0245" rpy="0 0 1.570796"/>
  </joint>

</robot>
