<?xml version="1.0"?>
<!-- Written by model/presets.py. Do not edit: run `python -m model.presets`.
     base_radius = 2.0: chosen: the base joints of a full flight simulator's hexapod lie on a circle of ~4 m
     base_half_angle = 0.17453292519943295: chosen: each pair 20° apart (0.69 m), room for two actuators' clevises
     platform_radius = 1.2: chosen: the cockpit's frame, 2.4 m across, carries the upper joints
     platform_half_angle = 0.17453292519943295: chosen: pairs 0.42 m apart, 120° from each other, 60° off the base pairs
     height = 1.9: chosen: neutral height of the upper joints above the lower ones; legs 2.32 m, 35° from vertical
     stroke = 0.7: chosen: ±0.35 m of ball-screw travel about the neutral length
     effort = 30000.0: chosen: N, the actuator's peak force, 3.6x the 8.4 kN a leg holds at rest
     velocity = 0.8: chosen: m/s, 4800 rpm of the motor through the 10 mm lead
-->
<robot name="hexapod">
  <link name="base"/>
  <link name="top">  <!-- payload: the paper's 4 t cockpit and its inertia (Appendix B), CoM 1 m above the joints (chosen) -->
    <inertial>
      <origin xyz="0.0 0.0 -1.0" rpy="0 0 0"/>
      <mass value="4000.0"/>
      <inertia ixx="2947.0" ixy="0.0" ixz="0.0" iyy="5667.0" iyz="0.0" izz="7947.0"/>
    </inertial>
  </link>
  <!-- the platform's pose: x, y, z, roll, pitch, yaw (docs/mechanisms.md) -->
  <joint name="top_float" type="floating">
    <parent link="base"/>
    <child link="top"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <!-- leg 1: universal joint at the base, ball screw along z, ball at the platform (2.3180 m at neutral) -->
  <link name="leg1_cross"/>
  <link name="leg1_cylinder">  <!-- chosen: motor, gear, screw and tube, CoM 0.55 m up the leg; slender tube m L²/12, L = 1.4 m -->
    <inertial>
      <origin xyz="0.0 0.0 0.55" rpy="0 0 0"/>
      <mass value="90.0"/>
      <inertia ixx="15.0" ixy="0.0" ixz="0.0" iyy="15.0" iyz="0.0" izz="0.5"/>
    </inertial>
  </link>
  <link name="leg1_rod">  <!-- chosen: the screw's nut and rod, CoM 0.6 m below the ball; m L²/12, L = 1.2 m -->
    <inertial>
      <origin xyz="0.0 0.0 -0.6" rpy="0 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="3.6" ixy="0.0" ixz="0.0" iyy="3.6" iyz="0.0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="leg1_ux" type="revolute">
    <parent link="base"/>
    <child link="leg1_cross"/>
    <origin xyz="1.969615506024416 0.34729635533386066 1.9" rpy="-3.141592653589793 -0.6099396201730887 2.6962540859538633"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg1_uy" type="revolute">
    <parent link="leg1_cross"/>
    <child link="leg1_cylinder"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg1_slide" type="prismatic">
    <parent link="leg1_cylinder"/>
    <child link="leg1_rod"/>
    <origin xyz="0.0 0.0 2.3179703779446594" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-0.35" upper="0.35" effort="30000.0" velocity="0.8"/>
  </joint>
  <!-- leg 2: universal joint at the base, ball screw along z, ball at the platform (2.3180 m at neutral) -->
  <link name="leg2_cross"/>
  <link name="leg2_cylinder">  <!-- chosen: motor, gear, screw and tube, CoM 0.55 m up the leg; slender tube m L²/12, L = 1.4 m -->
    <inertial>
      <origin xyz="0.0 0.0 0.55" rpy="0 0 0"/>
      <mass value="90.0"/>
      <inertia ixx="15.0" ixy="0.0" ixz="0.0" iyy="15.0" iyz="0.0" izz="0.5"/>
    </inertial>
  </link>
  <link name="leg2_rod">  <!-- chosen: the screw's nut and rod, CoM 0.6 m below the ball; m L²/12, L = 1.2 m -->
    <inertial>
      <origin xyz="0.0 0.0 -0.6" rpy="0 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="3.6" ixy="0.0" ixz="0.0" iyy="3.6" iyz="0.0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="leg2_ux" type="revolute">
    <parent link="base"/>
    <child link="leg2_cross"/>
    <origin xyz="1.969615506024416 -0.34729635533386066 1.9" rpy="3.141592653589793 -0.6099396201730886 -2.6962540859538637"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg2_uy" type="revolute">
    <parent link="leg2_cross"/>
    <child link="leg2_cylinder"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg2_slide" type="prismatic">
    <parent link="leg2_cylinder"/>
    <child link="leg2_rod"/>
    <origin xyz="0.0 0.0 2.317970377944659" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-0.35" upper="0.35" effort="30000.0" velocity="0.8"/>
  </joint>
  <!-- leg 3: universal joint at the base, ball screw along z, ball at the platform (2.3180 m at neutral) -->
  <link name="leg3_cross"/>
  <link name="leg3_cylinder">  <!-- chosen: motor, gear, screw and tube, CoM 0.55 m up the leg; slender tube m L²/12, L = 1.4 m -->
    <inertial>
      <origin xyz="0.0 0.0 0.55" rpy="0 0 0"/>
      <mass value="90.0"/>
      <inertia ixx="15.0" ixy="0.0" ixz="0.0" iyy="15.0" iyz="0.0" izz="0.5"/>
    </inertial>
  </link>
  <link name="leg3_rod">  <!-- chosen: the screw's nut and rod, CoM 0.6 m below the ball; m L²/12, L = 1.2 m -->
    <inertial>
      <origin xyz="0.0 0.0 -0.6" rpy="0 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="3.6" ixy="0.0" ixz="0.0" iyy="3.6" iyz="0.0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="leg3_ux" type="revolute">
    <parent link="base"/>
    <child link="leg3_cross"/>
    <origin xyz="-0.684040286651337 -1.8793852415718169 1.9" rpy="3.141592653589793 -0.6099396201730886 0.6018589835606682"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg3_uy" type="revolute">
    <parent link="leg3_cross"/>
    <child link="leg3_cylinder"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg3_slide" type="prismatic">
    <parent link="leg3_cylinder"/>
    <child link="leg3_rod"/>
    <origin xyz="0.0 0.0 2.317970377944659" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-0.35" upper="0.35" effort="30000.0" velocity="0.8"/>
  </joint>
  <!-- leg 4: universal joint at the base, ball screw along z, ball at the platform (2.3180 m at neutral) -->
  <link name="leg4_cross"/>
  <link name="leg4_cylinder">  <!-- chosen: motor, gear, screw and tube, CoM 0.55 m up the leg; slender tube m L²/12, L = 1.4 m -->
    <inertial>
      <origin xyz="0.0 0.0 0.55" rpy="0 0 0"/>
      <mass value="90.0"/>
      <inertia ixx="15.0" ixy="0.0" ixz="0.0" iyy="15.0" iyz="0.0" izz="0.5"/>
    </inertial>
  </link>
  <link name="leg4_rod">  <!-- chosen: the screw's nut and rod, CoM 0.6 m below the ball; m L²/12, L = 1.2 m -->
    <inertial>
      <origin xyz="0.0 0.0 -0.6" rpy="0 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="3.6" ixy="0.0" ixz="0.0" iyy="3.6" iyz="0.0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="leg4_ux" type="revolute">
    <parent link="base"/>
    <child link="leg4_cross"/>
    <origin xyz="-1.285575219373078 -1.5320888862379567 1.9" rpy="3.141592653589793 -0.6099396201730886 1.492536118832528"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg4_uy" type="revolute">
    <parent link="leg4_cross"/>
    <child link="leg4_cylinder"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg4_slide" type="prismatic">
    <parent link="leg4_cylinder"/>
    <child link="leg4_rod"/>
    <origin xyz="0.0 0.0 2.3179703779446594" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-0.35" upper="0.35" effort="30000.0" velocity="0.8"/>
  </joint>
  <!-- leg 5: universal joint at the base, ball screw along z, ball at the platform (2.3180 m at neutral) -->
  <link name="leg5_cross"/>
  <link name="leg5_cylinder">  <!-- chosen: motor, gear, screw and tube, CoM 0.55 m up the leg; slender tube m L²/12, L = 1.4 m -->
    <inertial>
      <origin xyz="0.0 0.0 0.55" rpy="0 0 0"/>
      <mass value="90.0"/>
      <inertia ixx="15.0" ixy="0.0" ixz="0.0" iyy="15.0" iyz="0.0" izz="0.5"/>
    </inertial>
  </link>
  <link name="leg5_rod">  <!-- chosen: the screw's nut and rod, CoM 0.6 m below the ball; m L²/12, L = 1.2 m -->
    <inertial>
      <origin xyz="0.0 0.0 -0.6" rpy="0 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="3.6" ixy="0.0" ixz="0.0" iyy="3.6" iyz="0.0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="leg5_ux" type="revolute">
    <parent link="base"/>
    <child link="leg5_cross"/>
    <origin xyz="-1.285575219373079 1.5320888862379558 1.9" rpy="-3.141592653589793 -0.6099396201730883 -1.4925361188325272"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg5_uy" type="revolute">
    <parent link="leg5_cross"/>
    <child link="leg5_cylinder"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg5_slide" type="prismatic">
    <parent link="leg5_cylinder"/>
    <child link="leg5_rod"/>
    <origin xyz="0.0 0.0 2.317970377944659" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-0.35" upper="0.35" effort="30000.0" velocity="0.8"/>
  </joint>
  <!-- leg 6: universal joint at the base, ball screw along z, ball at the platform (2.3180 m at neutral) -->
  <link name="leg6_cross"/>
  <link name="leg6_cylinder">  <!-- chosen: motor, gear, screw and tube, CoM 0.55 m up the leg; slender tube m L²/12, L = 1.4 m -->
    <inertial>
      <origin xyz="0.0 0.0 0.55" rpy="0 0 0"/>
      <mass value="90.0"/>
      <inertia ixx="15.0" ixy="0.0" ixz="0.0" iyy="15.0" iyz="0.0" izz="0.5"/>
    </inertial>
  </link>
  <link name="leg6_rod">  <!-- chosen: the screw's nut and rod, CoM 0.6 m below the ball; m L²/12, L = 1.2 m -->
    <inertial>
      <origin xyz="0.0 0.0 -0.6" rpy="0 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="3.6" ixy="0.0" ixz="0.0" iyy="3.6" iyz="0.0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="leg6_ux" type="revolute">
    <parent link="base"/>
    <child link="leg6_cross"/>
    <origin xyz="-0.6840402866513388 1.8793852415718164 1.9" rpy="3.141592653589793 -0.6099396201730889 -0.6018589835606674"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg6_uy" type="revolute">
    <parent link="leg6_cross"/>
    <child link="leg6_cylinder"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-0.7" upper="0.7" effort="10000.0" velocity="5.0"/>
  </joint>
  <joint name="leg6_slide" type="prismatic">
    <parent link="leg6_cylinder"/>
    <child link="leg6_rod"/>
    <origin xyz="0.0 0.0 2.3179703779446594" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-0.35" upper="0.35" effort="30000.0" velocity="0.8"/>
  </joint>
</robot>
