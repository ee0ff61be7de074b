<?xml version="1.0"?>
<!-- Modelled on the Booster K1 (22 DoF: 2 head, 2x4 arms, 2x6 legs) of the k1_tt report. No public joint table was found: every limit, effort, velocity, dimension and mass is a plausible kid-size value (about 0.95 m, 19.5 kg). -->
<robot name="k1">
  <link name="trunk">
    <inertial><origin xyz="0 0 0.12" rpy="0 0 0"/><mass value="6.5"/><inertia ixx="0.0663" ixy="0" ixz="0" iyy="0.0541667" iyz="0" izz="0.0229667"/></inertial>
    <collision><origin xyz="0 0 0.12" rpy="0 0 0"/><geometry><box size="0.1 0.18 0.3"/></geometry></collision>
    <visual><origin xyz="0 0 0.12" rpy="0 0 0"/><geometry><box size="0.1 0.18 0.3"/></geometry></visual>
  </link>
  <link name="head_yaw_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="3.2e-05" ixy="0" ixz="0" iyy="3.2e-05" iyz="0" izz="3.2e-05"/></inertial>
  </link>
  <!-- head_yaw_joint: limits plausible (no public K1 figure found) -->
  <joint name="head_yaw_joint" type="revolute"><parent link="trunk"/><child link="head_yaw_link"/><origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1.57" upper="1.57" effort="6" velocity="12"/></joint>
  <link name="head_pitch_link">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="0.8"/><inertia ixx="0.001352" ixy="0" ixz="0" iyy="0.001352" iyz="0" izz="0.001352"/></inertial>
    <collision><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><sphere radius="0.065"/></geometry></collision>
    <visual><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><sphere radius="0.065"/></geometry></visual>
  </link>
  <!-- head_pitch_joint: limits plausible (no public K1 figure found) -->
  <joint name="head_pitch_joint" type="revolute"><parent link="head_yaw_link"/><child link="head_pitch_link"/><origin xyz="0 0 0.02" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.35" upper="1.22" effort="6" velocity="12"/></joint>
  <link name="left_shoulder_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.4"/><inertia ixx="0.000196" ixy="0" ixz="0" iyy="0.000196" iyz="0" izz="0.000196"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></visual>
  </link>
  <!-- left_shoulder_pitch_joint: limits plausible (no public K1 figure found) -->
  <joint name="left_shoulder_pitch_joint" type="revolute"><parent link="trunk"/><child link="left_shoulder_pitch_link"/><origin xyz="0 0.12 0.24" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-3.31" upper="1.22" effort="18" velocity="18"/></joint>
  <link name="left_shoulder_roll_link">
    <inertial><origin xyz="0 0 -0.07" rpy="0 0 0"/><mass value="0.45"/><inertia ixx="0.00047625" ixy="0" ixz="0" iyy="0.00047625" iyz="0" izz="0.0002025"/></inertial>
    <collision><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.03" length="0.1"/></geometry></collision>
    <visual><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.03" length="0.1"/></geometry></visual>
  </link>
  <!-- left_shoulder_roll_joint: limits plausible (no public K1 figure found) -->
  <joint name="left_shoulder_roll_joint" type="revolute"><parent link="left_shoulder_pitch_link"/><child link="left_shoulder_roll_link"/><origin xyz="0 0.02 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.3" upper="1.57" effort="18" velocity="18"/></joint>
  <link name="left_elbow_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="3.2e-05" ixy="0" ixz="0" iyy="3.2e-05" iyz="0" izz="3.2e-05"/></inertial>
  </link>
  <!-- left_elbow_pitch_joint: limits plausible (no public K1 figure found) -->
  <joint name="left_elbow_pitch_joint" type="revolute"><parent link="left_shoulder_roll_link"/><child link="left_elbow_pitch_link"/><origin xyz="0 0 -0.14" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="-0.1" upper="2.1" effort="18" velocity="18"/></joint>
  <link name="left_elbow_yaw_link">
    <inertial><origin xyz="0 0 -0.08" rpy="0 0 0"/><mass value="0.4"/><inertia ixx="0.000411733" ixy="0" ixz="0" iyy="0.000411733" iyz="0" izz="0.0001568"/></inertial>
    <collision><origin xyz="0 0 -0.08" rpy="0 0 0"/><geometry><capsule radius="0.028" length="0.1"/></geometry></collision>
    <visual><origin xyz="0 0 -0.08" rpy="0 0 0"/><geometry><capsule radius="0.028" length="0.1"/></geometry></visual>
  </link>
  <!-- left_elbow_yaw_joint: limits plausible (no public K1 figure found) -->
  <joint name="left_elbow_yaw_joint" type="revolute"><parent link="left_elbow_pitch_link"/><child link="left_elbow_yaw_link"/><origin xyz="0 0 -0.02" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="18" velocity="18"/></joint>
  <link name="right_shoulder_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.4"/><inertia ixx="0.000196" ixy="0" ixz="0" iyy="0.000196" iyz="0" izz="0.000196"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></visual>
  </link>
  <!-- right_shoulder_pitch_joint: limits plausible (no public K1 figure found) -->
  <joint name="right_shoulder_pitch_joint" type="revolute"><parent link="trunk"/><child link="right_shoulder_pitch_link"/><origin xyz="0 -0.12 0.24" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-3.31" upper="1.22" effort="18" velocity="18"/></joint>
  <link name="right_shoulder_roll_link">
    <inertial><origin xyz="0 0 -0.07" rpy="0 0 0"/><mass value="0.45"/><inertia ixx="0.00047625" ixy="0" ixz="0" iyy="0.00047625" iyz="0" izz="0.0002025"/></inertial>
    <collision><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.03" length="0.1"/></geometry></collision>
    <visual><origin xyz="0 0 -0.07" rpy="0 0 0"/><geometry><capsule radius="0.03" length="0.1"/></geometry></visual>
  </link>
  <!-- right_shoulder_roll_joint: limits plausible (no public K1 figure found) -->
  <joint name="right_shoulder_roll_joint" type="revolute"><parent link="right_shoulder_pitch_link"/><child link="right_shoulder_roll_link"/><origin xyz="0 -0.02 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1.57" upper="0.3" effort="18" velocity="18"/></joint>
  <link name="right_elbow_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="3.2e-05" ixy="0" ixz="0" iyy="3.2e-05" iyz="0" izz="3.2e-05"/></inertial>
  </link>
  <!-- right_elbow_pitch_joint: limits plausible (no public K1 figure found) -->
  <joint name="right_elbow_pitch_joint" type="revolute"><parent link="right_shoulder_roll_link"/><child link="right_elbow_pitch_link"/><origin xyz="0 0 -0.14" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="-0.1" upper="2.1" effort="18" velocity="18"/></joint>
  <link name="right_elbow_yaw_link">
    <inertial><origin xyz="0 0 -0.08" rpy="0 0 0"/><mass value="0.4"/><inertia ixx="0.000411733" ixy="0" ixz="0" iyy="0.000411733" iyz="0" izz="0.0001568"/></inertial>
    <collision><origin xyz="0 0 -0.08" rpy="0 0 0"/><geometry><capsule radius="0.028" length="0.1"/></geometry></collision>
    <visual><origin xyz="0 0 -0.08" rpy="0 0 0"/><geometry><capsule radius="0.028" length="0.1"/></geometry></visual>
  </link>
  <!-- right_elbow_yaw_joint: limits plausible (no public K1 figure found) -->
  <joint name="right_elbow_yaw_joint" type="revolute"><parent link="right_elbow_pitch_link"/><child link="right_elbow_yaw_link"/><origin xyz="0 0 -0.02" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="18" velocity="18"/></joint>
  <link name="paddle">
    <inertial><origin xyz="0 0 0" rpy="0 1.5708 0"/><mass value="0.17"/><inertia ixx="0.000241102" ixy="0" ixz="0" iyy="0.000241102" iyz="0" izz="0.000478125"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.075" length="0.012"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.075" length="0.012"/></geometry></visual>
  </link>
  <joint name="paddle_mount" type="fixed"><parent link="right_elbow_yaw_link"/><child link="paddle"/><origin xyz="0 0 -0.24" rpy="0 0 0"/></joint>
  <link name="left_hip_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.000294" ixy="0" ixz="0" iyy="0.000294" iyz="0" izz="0.000294"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></visual>
  </link>
  <!-- left_hip_pitch_joint: limits plausible (no public K1 figure found) -->
  <joint name="left_hip_pitch_joint" type="revolute"><parent link="trunk"/><child link="left_hip_pitch_link"/><origin xyz="0 0.05 -0.06" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.8" upper="1.57" effort="30" velocity="20"/></joint>
  <link name="left_hip_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="9.6e-05" ixy="0" ixz="0" iyy="9.6e-05" iyz="0" izz="9.6e-05"/></inertial>
  </link>
  <!-- left_hip_roll_joint: limits plausible (no public K1 figure found) -->
  <joint name="left_hip_roll_joint" type="revolute"><parent link="left_hip_pitch_link"/><child link="left_hip_roll_link"/><origin xyz="0 0.02 -0.02" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.3" upper="1.57" effort="30" velocity="20"/></joint>
  <link name="left_hip_yaw_link">
    <inertial><origin xyz="0 0 -0.1" rpy="0 0 0"/><mass value="1.1"/><inertia ixx="0.00135667" ixy="0" ixz="0" iyy="0.00135667" iyz="0" izz="0.00088"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><capsule radius="0.04" length="0.1"/></geometry></collision>
    <visual><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><capsule radius="0.04" length="0.1"/></geometry></visual>
  </link>
  <!-- left_hip_yaw_joint: limits plausible (no public K1 figure found) -->
  <joint name="left_hip_yaw_joint" type="revolute"><parent link="left_hip_roll_link"/><child link="left_hip_yaw_link"/><origin xyz="0 0 -0.05" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="30" velocity="20"/></joint>
  <link name="left_knee_link">
    <inertial><origin xyz="0 0 -0.1" rpy="0 0 0"/><mass value="1"/><inertia ixx="0.00150625" ixy="0" ixz="0" iyy="0.00150625" iyz="0" izz="0.0006125"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><capsule radius="0.035" length="0.12"/></geometry></collision>
    <visual><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><capsule radius="0.035" length="0.12"/></geometry></visual>
  </link>
  <!-- left_knee_joint: limits plausible (no public K1 figure found) -->
  <joint name="left_knee_joint" type="revolute"><parent link="left_hip_yaw_link"/><child link="left_knee_link"/><origin xyz="0 0 -0.2" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.05" upper="2.3" effort="60" velocity="14"/></joint>
  <link name="left_ankle_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="8e-06" ixy="0" ixz="0" iyy="8e-06" iyz="0" izz="8e-06"/></inertial>
  </link>
  <!-- left_ankle_pitch_joint: limits plausible (no public K1 figure found) -->
  <joint name="left_ankle_pitch_joint" type="revolute"><parent link="left_knee_link"/><child link="left_ankle_pitch_link"/><origin xyz="0 0 -0.21" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.87" upper="0.35" effort="20" velocity="20"/></joint>
  <link name="left_ankle_roll_link">
    <inertial><origin xyz="0.025 0 -0.015" rpy="0 0 0"/><mass value="0.35"/><inertia ixx="0.00013125" ixy="0" ixz="0" iyy="0.0006825" iyz="0" izz="0.00076125"/></inertial>
    <collision><origin xyz="0.025 0 -0.015" rpy="0 0 0"/><geometry><box size="0.15 0.06 0.03"/></geometry></collision>
    <visual><origin xyz="0.025 0 -0.015" rpy="0 0 0"/><geometry><box size="0.15 0.06 0.03"/></geometry></visual>
  </link>
  <!-- left_ankle_roll_joint: limits plausible (no public K1 figure found) -->
  <joint name="left_ankle_roll_joint" type="revolute"><parent link="left_ankle_pitch_link"/><child link="left_ankle_roll_link"/><origin xyz="0 0 -0.015" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.3" upper="0.3" effort="20" velocity="20"/></joint>
  <link name="right_hip_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.000294" ixy="0" ixz="0" iyy="0.000294" iyz="0" izz="0.000294"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></visual>
  </link>
  <!-- right_hip_pitch_joint: limits plausible (no public K1 figure found) -->
  <joint name="right_hip_pitch_joint" type="revolute"><parent link="trunk"/><child link="right_hip_pitch_link"/><origin xyz="0 -0.05 -0.06" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.8" upper="1.57" effort="30" velocity="20"/></joint>
  <link name="right_hip_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="9.6e-05" ixy="0" ixz="0" iyy="9.6e-05" iyz="0" izz="9.6e-05"/></inertial>
  </link>
  <!-- right_hip_roll_joint: limits plausible (no public K1 figure found) -->
  <joint name="right_hip_roll_joint" type="revolute"><parent link="right_hip_pitch_link"/><child link="right_hip_roll_link"/><origin xyz="0 -0.02 -0.02" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1.57" upper="0.3" effort="30" velocity="20"/></joint>
  <link name="right_hip_yaw_link">
    <inertial><origin xyz="0 0 -0.1" rpy="0 0 0"/><mass value="1.1"/><inertia ixx="0.00135667" ixy="0" ixz="0" iyy="0.00135667" iyz="0" izz="0.00088"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><capsule radius="0.04" length="0.1"/></geometry></collision>
    <visual><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><capsule radius="0.04" length="0.1"/></geometry></visual>
  </link>
  <!-- right_hip_yaw_joint: limits plausible (no public K1 figure found) -->
  <joint name="right_hip_yaw_joint" type="revolute"><parent link="right_hip_roll_link"/><child link="right_hip_yaw_link"/><origin xyz="0 0 -0.05" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="30" velocity="20"/></joint>
  <link name="right_knee_link">
    <inertial><origin xyz="0 0 -0.1" rpy="0 0 0"/><mass value="1"/><inertia ixx="0.00150625" ixy="0" ixz="0" iyy="0.00150625" iyz="0" izz="0.0006125"/></inertial>
    <collision><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><capsule radius="0.035" length="0.12"/></geometry></collision>
    <visual><origin xyz="0 0 -0.1" rpy="0 0 0"/><geometry><capsule radius="0.035" length="0.12"/></geometry></visual>
  </link>
  <!-- right_knee_joint: limits plausible (no public K1 figure found) -->
  <joint name="right_knee_joint" type="revolute"><parent link="right_hip_yaw_link"/><child link="right_knee_link"/><origin xyz="0 0 -0.2" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.05" upper="2.3" effort="60" velocity="14"/></joint>
  <link name="right_ankle_pitch_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="8e-06" ixy="0" ixz="0" iyy="8e-06" iyz="0" izz="8e-06"/></inertial>
  </link>
  <!-- right_ankle_pitch_joint: limits plausible (no public K1 figure found) -->
  <joint name="right_ankle_pitch_joint" type="revolute"><parent link="right_knee_link"/><child link="right_ankle_pitch_link"/><origin xyz="0 0 -0.21" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.87" upper="0.35" effort="20" velocity="20"/></joint>
  <link name="right_ankle_roll_link">
    <inertial><origin xyz="0.025 0 -0.015" rpy="0 0 0"/><mass value="0.35"/><inertia ixx="0.00013125" ixy="0" ixz="0" iyy="0.0006825" iyz="0" izz="0.00076125"/></inertial>
    <collision><origin xyz="0.025 0 -0.015" rpy="0 0 0"/><geometry><box size="0.15 0.06 0.03"/></geometry></collision>
    <visual><origin xyz="0.025 0 -0.015" rpy="0 0 0"/><geometry><box size="0.15 0.06 0.03"/></geometry></visual>
  </link>
  <!-- right_ankle_roll_joint: limits plausible (no public K1 figure found) -->
  <joint name="right_ankle_roll_joint" type="revolute"><parent link="right_ankle_pitch_link"/><child link="right_ankle_roll_link"/><origin xyz="0 0 -0.015" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.3" upper="0.3" effort="20" velocity="20"/></joint>
</robot>
