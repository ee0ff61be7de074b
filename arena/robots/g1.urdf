<?xml version="1.0"?>
<!-- Modelled on the Unitree G1 (29 DoF). Joint limits, efforts and velocities marked public come from Unitree's g1_29dof URDF; link dimensions and masses are plausible human-scaled values that add up to about the G1's published 1.32 m and 35 kg. -->
<robot name="g1">
  <link name="pelvis">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="3.8"/><inertia ixx="0.0198867" ixy="0" ixz="0" iyy="0.00912" iyz="0" izz="0.0198867"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.12 0.22 0.12"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.12 0.22 0.12"/></geometry></visual>
  </link>
  <link name="left_hip_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.35"/><inertia ixx="0.0010935" ixy="0" ixz="0" iyy="0.0010935" iyz="0" izz="0.0010935"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></visual>
  </link>
  <!-- left_hip_pitch_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_hip_pitch_joint" type="revolute"><parent link="pelvis"/><child link="left_hip_pitch_link"/><origin xyz="0 0.064 -0.1" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.5307" upper="2.8798" effort="88" velocity="32"/></joint>
  <link name="left_hip_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.5"/><inertia ixx="0.001215" ixy="0" ixz="0" iyy="0.001215" iyz="0" izz="0.001215"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></visual>
  </link>
  <!-- left_hip_roll_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_hip_roll_joint" type="revolute"><parent link="left_hip_pitch_link"/><child link="left_hip_roll_link"/><origin xyz="0 0.05 -0.03" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.5236" upper="2.9671" effort="139" velocity="20"/></joint>
  <link name="left_hip_yaw_link">
    <inertial><origin xyz="0 0 -0.13" rpy="0 0 0"/><mass value="1.7"/><inertia ixx="0.00383917" ixy="0" ixz="0" iyy="0.00383917" iyz="0" izz="0.002125"/></inertial>
    <collision><origin xyz="0 0 -0.13" rpy="0 0 0"/><geometry><capsule radius="0.05" length="0.14"/></geometry></collision>
    <visual><origin xyz="0 0 -0.13" rpy="0 0 0"/><geometry><capsule radius="0.05" length="0.14"/></geometry></visual>
  </link>
  <!-- left_hip_yaw_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_hip_yaw_joint" type="revolute"><parent link="left_hip_roll_link"/><child link="left_hip_yaw_link"/><origin xyz="0 0 -0.08" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.7576" upper="2.7576" effort="88" velocity="32"/></joint>
  <link name="left_knee_link">
    <inertial><origin xyz="0 0 -0.15" rpy="0 0 0"/><mass value="1.9"/><inertia ixx="0.00609187" ixy="0" ixz="0" iyy="0.00609187" iyz="0" izz="0.00192375"/></inertial>
    <collision><origin xyz="0 0 -0.15" rpy="0 0 0"/><geometry><capsule radius="0.045" length="0.18"/></geometry></collision>
    <visual><origin xyz="0 0 -0.15" rpy="0 0 0"/><geometry><capsule radius="0.045" length="0.18"/></geometry></visual>
  </link>
  <!-- left_knee_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_knee_joint" type="revolute"><parent link="left_hip_yaw_link"/><child link="left_knee_link"/><origin xyz="0 0 -0.25" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.087267" upper="2.8798" effort="139" velocity="20"/></joint>
  <link name="left_ankle_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.07"/><inertia ixx="1.12e-05" ixy="0" ixz="0" iyy="1.12e-05" iyz="0" izz="1.12e-05"/></inertial>
  </link>
  <!-- left_ankle_pitch_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_ankle_pitch_joint" type="revolute"><parent link="left_knee_link"/><child link="left_ankle_pitch_link"/><origin xyz="0 0 -0.3" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.87267" upper="0.5236" effort="50" velocity="37"/></joint>
  <link name="left_ankle_roll_link">
    <inertial><origin xyz="0.035 0 -0.02" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.00208" iyz="0" izz="0.00232"/></inertial>
    <collision><origin xyz="0.035 0 -0.02" rpy="0 0 0"/><geometry><box size="0.2 0.08 0.04"/></geometry></collision>
    <visual><origin xyz="0.035 0 -0.02" rpy="0 0 0"/><geometry><box size="0.2 0.08 0.04"/></geometry></visual>
  </link>
  <!-- left_ankle_roll_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_ankle_roll_joint" type="revolute"><parent link="left_ankle_pitch_link"/><child link="left_ankle_roll_link"/><origin xyz="0 0 -0.017" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.2618" upper="0.2618" effort="50" velocity="37"/></joint>
  <link name="right_hip_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.35"/><inertia ixx="0.0010935" ixy="0" ixz="0" iyy="0.0010935" iyz="0" izz="0.0010935"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></visual>
  </link>
  <!-- right_hip_pitch_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_hip_pitch_joint" type="revolute"><parent link="pelvis"/><child link="right_hip_pitch_link"/><origin xyz="0 -0.064 -0.1" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.5307" upper="2.8798" effort="88" velocity="32"/></joint>
  <link name="right_hip_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.5"/><inertia ixx="0.001215" ixy="0" ixz="0" iyy="0.001215" iyz="0" izz="0.001215"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></visual>
  </link>
  <!-- right_hip_roll_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_hip_roll_joint" type="revolute"><parent link="right_hip_pitch_link"/><child link="right_hip_roll_link"/><origin xyz="0 -0.05 -0.03" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-2.9671" upper="0.5236" effort="139" velocity="20"/></joint>
  <link name="right_hip_yaw_link">
    <inertial><origin xyz="0 0 -0.13" rpy="0 0 0"/><mass value="1.7"/><inertia ixx="0.00383917" ixy="0" ixz="0" iyy="0.00383917" iyz="0" izz="0.002125"/></inertial>
    <collision><origin xyz="0 0 -0.13" rpy="0 0 0"/><geometry><capsule radius="0.05" length="0.14"/></geometry></collision>
    <visual><origin xyz="0 0 -0.13" rpy="0 0 0"/><geometry><capsule radius="0.05" length="0.14"/></geometry></visual>
  </link>
  <!-- right_hip_yaw_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_hip_yaw_joint" type="revolute"><parent link="right_hip_roll_link"/><child link="right_hip_yaw_link"/><origin xyz="0 0 -0.08" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.7576" upper="2.7576" effort="88" velocity="32"/></joint>
  <link name="right_knee_link">
    <inertial><origin xyz="0 0 -0.15" rpy="0 0 0"/><mass value="1.9"/><inertia ixx="0.00609187" ixy="0" ixz="0" iyy="0.00609187" iyz="0" izz="0.00192375"/></inertial>
    <collision><origin xyz="0 0 -0.15" rpy="0 0 0"/><geometry><capsule radius="0.045" length="0.18"/></geometry></collision>
    <visual><origin xyz="0 0 -0.15" rpy="0 0 0"/><geometry><capsule radius="0.045" length="0.18"/></geometry></visual>
  </link>
  <!-- right_knee_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_knee_joint" type="revolute"><parent link="right_hip_yaw_link"/><child link="right_knee_link"/><origin xyz="0 0 -0.25" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.087267" upper="2.8798" effort="139" velocity="20"/></joint>
  <link name="right_ankle_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.07"/><inertia ixx="1.12e-05" ixy="0" ixz="0" iyy="1.12e-05" iyz="0" izz="1.12e-05"/></inertial>
  </link>
  <!-- right_ankle_pitch_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_ankle_pitch_joint" type="revolute"><parent link="right_knee_link"/><child link="right_ankle_pitch_link"/><origin xyz="0 0 -0.3" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.87267" upper="0.5236" effort="50" velocity="37"/></joint>
  <link name="right_ankle_roll_link">
    <inertial><origin xyz="0.035 0 -0.02" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.00208" iyz="0" izz="0.00232"/></inertial>
    <collision><origin xyz="0.035 0 -0.02" rpy="0 0 0"/><geometry><box size="0.2 0.08 0.04"/></geometry></collision>
    <visual><origin xyz="0.035 0 -0.02" rpy="0 0 0"/><geometry><box size="0.2 0.08 0.04"/></geometry></visual>
  </link>
  <!-- right_ankle_roll_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_ankle_roll_joint" type="revolute"><parent link="right_ankle_pitch_link"/><child link="right_ankle_roll_link"/><origin xyz="0 0 -0.017" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.2618" upper="0.2618" effort="50" velocity="37"/></joint>
  <link name="waist_yaw_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="3.2e-05" ixy="0" ixz="0" iyy="3.2e-05" iyz="0" izz="3.2e-05"/></inertial>
  </link>
  <!-- waist_yaw_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="waist_yaw_joint" type="revolute"><parent link="pelvis"/><child link="waist_yaw_link"/><origin xyz="0 0 0.06" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.618" upper="2.618" effort="88" velocity="32"/></joint>
  <link name="waist_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="3.2e-05" ixy="0" ixz="0" iyy="3.2e-05" iyz="0" izz="3.2e-05"/></inertial>
  </link>
  <!-- waist_roll_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="waist_roll_joint" type="revolute"><parent link="waist_yaw_link"/><child link="waist_roll_link"/><origin xyz="0 0 0.035" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.52" upper="0.52" effort="50" velocity="37"/></joint>
  <link name="torso_link">
    <inertial><origin xyz="0 0 0.17" rpy="0 0 0"/><mass value="7.8"/><inertia ixx="0.09594" ixy="0" ixz="0" iyy="0.06786" iyz="0" izz="0.0468"/></inertial>
    <collision><origin xyz="0 0 0.17" rpy="0 0 0"/><geometry><box size="0.12 0.24 0.3"/></geometry></collision>
    <visual><origin xyz="0 0 0.17" rpy="0 0 0"/><geometry><box size="0.12 0.24 0.3"/></geometry></visual>
  </link>
  <!-- waist_pitch_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="waist_pitch_joint" type="revolute"><parent link="waist_roll_link"/><child link="torso_link"/><origin xyz="0 0 0.02" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.52" upper="0.52" effort="50" velocity="37"/></joint>
  <link name="head_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.2"/><inertia ixx="0.0027" ixy="0" ixz="0" iyy="0.0027" iyz="0" izz="0.0027"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.075"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.075"/></geometry></visual>
  </link>
  <joint name="head_mount" type="fixed"><parent link="torso_link"/><child link="head_link"/><origin xyz="0 0 0.42" rpy="0 0 0"/></joint>
  <link name="left_shoulder_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.7"/><inertia ixx="0.000567" ixy="0" ixz="0" iyy="0.000567" iyz="0" izz="0.000567"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></visual>
  </link>
  <!-- left_shoulder_pitch_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_shoulder_pitch_joint" type="revolute"><parent link="torso_link"/><child link="left_shoulder_pitch_link"/><origin xyz="0 0.16 0.3" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-3.0892" upper="2.6704" effort="25" velocity="37"/></joint>
  <link name="left_shoulder_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.64"/><inertia ixx="0.0001024" ixy="0" ixz="0" iyy="0.0001024" iyz="0" izz="0.0001024"/></inertial>
  </link>
  <!-- left_shoulder_roll_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_shoulder_roll_joint" type="revolute"><parent link="left_shoulder_pitch_link"/><child link="left_shoulder_roll_link"/><origin xyz="0 0.03 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1.5882" upper="2.2515" effort="25" velocity="37"/></joint>
  <link name="left_shoulder_yaw_link">
    <inertial><origin xyz="0 0 -0.07" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.00074" ixy="0" ixz="0" iyy="0.00074" iyz="0" izz="0.00048"/></inertial>
    <collision><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.04" length="0.1"/></geometry></collision>
    <visual><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.04" length="0.1"/></geometry></visual>
  </link>
  <!-- left_shoulder_yaw_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_shoulder_yaw_joint" type="revolute"><parent link="left_shoulder_roll_link"/><child link="left_shoulder_yaw_link"/><origin xyz="0 0 -0.02" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.618" upper="2.618" effort="25" velocity="37"/></joint>
  <link name="left_elbow_link">
    <inertial><origin xyz="0 0 -0.07" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.00050375" ixy="0" ixz="0" iyy="0.00050375" iyz="0" izz="0.0003675"/></inertial>
    <collision><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.035" length="0.08"/></geometry></collision>
    <visual><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.035" length="0.08"/></geometry></visual>
  </link>
  <!-- left_elbow_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_elbow_joint" type="revolute"><parent link="left_shoulder_yaw_link"/><child link="left_elbow_link"/><origin xyz="0 0 -0.16" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="-1.0472" upper="2.0944" effort="25" velocity="37"/></joint>
  <link name="left_wrist_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="1.6e-05" ixy="0" ixz="0" iyy="1.6e-05" iyz="0" izz="1.6e-05"/></inertial>
  </link>
  <!-- left_wrist_roll_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_wrist_roll_joint" type="revolute"><parent link="left_elbow_link"/><child link="left_wrist_roll_link"/><origin xyz="0 0 -0.12" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1.97222" upper="1.97222" effort="25" velocity="37"/></joint>
  <link name="left_wrist_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="1.6e-05" ixy="0" ixz="0" iyy="1.6e-05" iyz="0" izz="1.6e-05"/></inertial>
  </link>
  <!-- left_wrist_pitch_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_wrist_pitch_joint" type="revolute"><parent link="left_wrist_roll_link"/><child link="left_wrist_pitch_link"/><origin xyz="0 0 -0.04" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.61443" upper="1.61443" effort="5" velocity="22"/></joint>
  <link name="left_wrist_yaw_link">
    <inertial><origin xyz="0 0 -0.05" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.00025" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.00013"/></inertial>
    <collision><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><box size="0.04 0.06 0.08"/></geometry></collision>
    <visual><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><box size="0.04 0.06 0.08"/></geometry></visual>
  </link>
  <!-- left_wrist_yaw_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="left_wrist_yaw_joint" type="revolute"><parent link="left_wrist_pitch_link"/><child link="left_wrist_yaw_link"/><origin xyz="0 0 -0.03" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1.61443" upper="1.61443" effort="5" velocity="22"/></joint>
  <link name="right_shoulder_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.7"/><inertia ixx="0.000567" ixy="0" ixz="0" iyy="0.000567" iyz="0" izz="0.000567"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></visual>
  </link>
  <!-- right_shoulder_pitch_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_shoulder_pitch_joint" type="revolute"><parent link="torso_link"/><child link="right_shoulder_pitch_link"/><origin xyz="0 -0.16 0.3" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-3.0892" upper="2.6704" effort="25" velocity="37"/></joint>
  <link name="right_shoulder_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.64"/><inertia ixx="0.0001024" ixy="0" ixz="0" iyy="0.0001024" iyz="0" izz="0.0001024"/></inertial>
  </link>
  <!-- right_shoulder_roll_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_shoulder_roll_joint" type="revolute"><parent link="right_shoulder_pitch_link"/><child link="right_shoulder_roll_link"/><origin xyz="0 -0.03 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-2.2515" upper="1.5882" effort="25" velocity="37"/></joint>
  <link name="right_shoulder_yaw_link">
    <inertial><origin xyz="0 0 -0.07" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.00074" ixy="0" ixz="0" iyy="0.00074" iyz="0" izz="0.00048"/></inertial>
    <collision><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.04" length="0.1"/></geometry></collision>
    <visual><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.04" length="0.1"/></geometry></visual>
  </link>
  <!-- right_shoulder_yaw_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_shoulder_yaw_joint" type="revolute"><parent link="right_shoulder_roll_link"/><child link="right_shoulder_yaw_link"/><origin xyz="0 0 -0.02" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.618" upper="2.618" effort="25" velocity="37"/></joint>
  <link name="right_elbow_link">
    <inertial><origin xyz="0 0 -0.07" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.00050375" ixy="0" ixz="0" iyy="0.00050375" iyz="0" izz="0.0003675"/></inertial>
    <collision><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.035" length="0.08"/></geometry></collision>
    <visual><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.035" length="0.08"/></geometry></visual>
  </link>
  <!-- right_elbow_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_elbow_joint" type="revolute"><parent link="right_shoulder_yaw_link"/><child link="right_elbow_link"/><origin xyz="0 0 -0.16" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="-1.0472" upper="2.0944" effort="25" velocity="37"/></joint>
  <link name="right_wrist_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="1.6e-05" ixy="0" ixz="0" iyy="1.6e-05" iyz="0" izz="1.6e-05"/></inertial>
  </link>
  <!-- right_wrist_roll_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_wrist_roll_joint" type="revolute"><parent link="right_elbow_link"/><child link="right_wrist_roll_link"/><origin xyz="0 0 -0.12" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1.97222" upper="1.97222" effort="25" velocity="37"/></joint>
  <link name="right_wrist_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="1.6e-05" ixy="0" ixz="0" iyy="1.6e-05" iyz="0" izz="1.6e-05"/></inertial>
  </link>
  <!-- right_wrist_pitch_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_wrist_pitch_joint" type="revolute"><parent link="right_wrist_roll_link"/><child link="right_wrist_pitch_link"/><origin xyz="0 0 -0.04" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.61443" upper="1.61443" effort="5" velocity="22"/></joint>
  <link name="right_wrist_yaw_link">
    <inertial><origin xyz="0 0 -0.05" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.00025" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.00013"/></inertial>
    <collision><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><box size="0.04 0.06 0.08"/></geometry></collision>
    <visual><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><box size="0.04 0.06 0.08"/></geometry></visual>
  </link>
  <!-- right_wrist_yaw_joint: limits public (Unitree g1_29dof URDF) -->
  <joint name="right_wrist_yaw_joint" type="revolute"><parent link="right_wrist_pitch_link"/><child link="right_wrist_yaw_link"/><origin xyz="0 0 -0.03" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1.61443" upper="1.61443" effort="5" velocity="22"/></joint>
  <link name="paddle">
    <inertial><origin xyz="0 0 0" rpy="0 1.5708 0"/><mass value="0.17"/><inertia ixx="0.000241102" ixy="0" ixz="0" iyy="0.000241102" iyz="0" izz="0.000478125"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.075" length="0.012"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.075" length="0.012"/></geometry></visual>
  </link>
  <joint name="paddle_mount" type="fixed"><parent link="right_wrist_yaw_link"/><child link="paddle"/><origin xyz="0 0 -0.2" rpy="0 0 0"/></joint>
</robot>
