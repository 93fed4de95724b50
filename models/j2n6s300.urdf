<?xml version="1.0"?>
<!--
  Kinova JACO2 6-DOF, non-spherical 60-degree wrist (j2n6s300): kinematic chain, collision
  geometry and the three fingers.
  Written for assembly_assist from the joint origins of kinova-ros (kinova_description,
  j2n6s300.xacro); see docs/planner.md. Every joint axis is z.
  Joints 1, 4, 5 and 6 are multi-turn ("continuous" on the real arm). They are declared
  revolute with explicit wide limits (+-4 pi) because pytorch-kinematics reads continuous
  joints as limited to (0, 0). Joints 2 and 3: 47..313 deg and 19..341 deg.
  Limit velocity = hardware maximum (36 deg/s joints 1-3, 48 deg/s joints 4-6); effort in N m.
  Collision geometry: one cylinder per actuator housing (base, shoulder, wrists, hand, fingers)
  along its mesh's axis, and capsules (a cylinder with a sphere at each end) for the arm and
  forearm tubes. Each shape encloses the vertices of the kinova-ros mesh of its link
  (kinova_description/meshes: base, shoulder, arm, forearm, wrist, hand_3finger,
  finger_proximal, finger_distal), its radius rounded up to the millimetre: actuator housings
  0.041 m in radius (bounding radius 0.046-0.051 m with connectors and tubes), wrists 0.044 m,
  hand 0.060 m, fingers 0.015-0.018 m.
  Fingers as in kinova-ros (kinova_finger_set.xacro, kinova_common.xacro): three revolute
  joints j2n6s300_joint_finger_1..3 on link_6, 0 (open) to 1.51 rad, origins and rotations from
  there. The distal links (finger tips) are passive: fixed here, 0.044 m along the proximal link,
  so that robot_state_publisher needs no state for them. The fingers branch off link_6, outside
  the serial chain from the base to j2n6s300_end_effector that the planner's IK uses.
-->
<robot name="j2n6s300">
  <link name="j2n6s300_link_base">
    <collision>
      <origin xyz="0 0 0.0784" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.157"/></geometry>
    </collision>
  </link>
  <link name="j2n6s300_link_1">
    <collision>
      <origin xyz="0 0 -0.0800" rpy="0 0 0"/>
      <geometry><cylinder radius="0.051" length="0.16"/></geometry>
    </collision>
  </link>
  <link name="j2n6s300_link_2">
    <collision>
      <origin xyz="0 -0.2050 -0.0215" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.047" length="0.4174"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.4137 -0.0215" rpy="0 0 0"/>
      <geometry><sphere radius="0.047"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.0037 -0.0215" rpy="0 0 0"/>
      <geometry><sphere radius="0.047"/></geometry>
    </collision>
  </link>
  <link name="j2n6s300_link_3">
    <collision>
      <origin xyz="0 0.0830 -0.0115" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.1854"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.0097 -0.0115" rpy="0 0 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.1757 -0.0115" rpy="0 0 0"/>
      <geometry><sphere radius="0.046"/></geometry>
    </collision>
  </link>
  <link name="j2n6s300_link_4">
    <collision>
      <origin xyz="0 -0.0106 -0.0457" rpy="0 0 0"/>
      <geometry><cylinder radius="0.044" length="0.0914"/></geometry>
    </collision>
  </link>
  <link name="j2n6s300_link_5">
    <collision>
      <origin xyz="0 -0.0106 -0.0457" rpy="0 0 0"/>
      <geometry><cylinder radius="0.044" length="0.0914"/></geometry>
    </collision>
  </link>
  <link name="j2n6s300_link_6">
    <collision>
      <origin xyz="0 0.0017 -0.0605" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.121"/></geometry>
    </collision>
  </link>
  <link name="j2n6s300_end_effector"/>

  <joint name="j2n6s300_joint_1" type="revolute">
    <parent link="j2n6s300_link_base"/>
    <child link="j2n6s300_link_1"/>
    <origin xyz="0 0 0.15675" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.566370614359172" upper="12.566370614359172" effort="40" velocity="0.628"/>
  </joint>

  <joint name="j2n6s300_joint_2" type="revolute">
    <parent link="j2n6s300_link_1"/>
    <child link="j2n6s300_link_2"/>
    <origin xyz="0 0.0016 -0.11875" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.8203047484373349" upper="5.462880558742252" effort="80" velocity="0.628"/>
  </joint>

  <joint name="j2n6s300_joint_3" type="revolute">
    <parent link="j2n6s300_link_2"/>
    <child link="j2n6s300_link_3"/>
    <origin xyz="0 -0.410 0" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.33161255787892263" upper="5.951572749300664" effort="40" velocity="0.628"/>
  </joint>

  <joint name="j2n6s300_joint_4" type="revolute">
    <parent link="j2n6s300_link_3"/>
    <child link="j2n6s300_link_4"/>
    <origin xyz="0 0.2073 -0.0114" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.566370614359172" upper="12.566370614359172" effort="20" velocity="0.838"/>
  </joint>

  <joint name="j2n6s300_joint_5" type="revolute">
    <parent link="j2n6s300_link_4"/>
    <child link="j2n6s300_link_5"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.566370614359172" upper="12.566370614359172" effort="20" velocity="0.838"/>
  </joint>

  <joint name="j2n6s300_joint_6" type="revolute">
    <parent link="j2n6s300_link_5"/>
    <child link="j2n6s300_link_6"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.566370614359172" upper="12.566370614359172" effort="20" velocity="0.838"/>
  </joint>

  <joint name="j2n6s300_joint_end_effector" type="fixed">
    <parent link="j2n6s300_link_6"/>
    <child link="j2n6s300_end_effector"/>
    <origin xyz="0 0 -0.16" rpy="3.141592653589793 0 1.5707963267948966"/>
  </joint>
  <link name="j2n6s300_link_finger_1">
    <collision>
      <origin xyz="0.0216 -0.0080 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.018" length="0.058"/></geometry>
    </collision>
  </link>
  <joint name="j2n6s300_joint_finger_1" type="revolute">
    <parent link="j2n6s300_link_6"/>
    <child link="j2n6s300_link_finger_1"/>
    <origin xyz="0.00279 0.03126 -0.11467" rpy="-1.7047873384941834 0.6476144647144773 1.67317415161155"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.51" effort="2" velocity="1"/>
  </joint>
  <link name="j2n6s300_link_finger_tip_1">
    <collision>
      <origin xyz="0.0171 -0.0045 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.053"/></geometry>
    </collision>
  </link>
  <joint name="j2n6s300_joint_finger_tip_1" type="fixed">
    <parent link="j2n6s300_link_finger_1"/>
    <child link="j2n6s300_link_finger_tip_1"/>
    <origin xyz="0.044 -0.003 0" rpy="0 0 0"/>
  </joint>

  <link name="j2n6s300_link_finger_2">
    <collision>
      <origin xyz="0.0216 -0.0080 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.018" length="0.058"/></geometry>
    </collision>
  </link>
  <joint name="j2n6s300_joint_finger_2" type="revolute">
    <parent link="j2n6s300_link_6"/>
    <child link="j2n6s300_link_finger_2"/>
    <origin xyz="0.02226 -0.02707 -0.11482" rpy="-1.570796327 0.649262481663582 -1.38614049188413"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.51" effort="2" velocity="1"/>
  </joint>
  <link name="j2n6s300_link_finger_tip_2">
    <collision>
      <origin xyz="0.0171 -0.0045 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.053"/></geometry>
    </collision>
  </link>
  <joint name="j2n6s300_joint_finger_tip_2" type="fixed">
    <parent link="j2n6s300_link_finger_2"/>
    <child link="j2n6s300_link_finger_tip_2"/>
    <origin xyz="0.044 -0.003 0" rpy="0 0 0"/>
  </joint>

  <link name="j2n6s300_link_finger_3">
    <collision>
      <origin xyz="0.0216 -0.0080 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.018" length="0.058"/></geometry>
    </collision>
  </link>
  <joint name="j2n6s300_joint_finger_3" type="revolute">
    <parent link="j2n6s300_link_6"/>
    <child link="j2n6s300_link_finger_3"/>
    <origin xyz="-0.02226 -0.02707 -0.11482" rpy="-1.570796327 0.649262481663582 -1.75545216211587"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.51" effort="2" velocity="1"/>
  </joint>
  <link name="j2n6s300_link_finger_tip_3">
    <collision>
      <origin xyz="0.0171 -0.0045 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.053"/></geometry>
    </collision>
  </link>
  <joint name="j2n6s300_joint_finger_tip_3" type="fixed">
    <parent link="j2n6s300_link_finger_3"/>
    <child link="j2n6s300_link_finger_tip_3"/>
    <origin xyz="0.044 -0.003 0" rpy="0 0 0"/>
  </joint>
</robot>
