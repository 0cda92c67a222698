<?xml version="1.0"?>
<!-- Written by model/presets.py. Do not edit: run `python -m model.presets`.
     base_radius = 0.55: chosen: the motors' shafts on a circle 1.1 m across, under a seat's frame
     base_half_angle = 0.17453292519943295: chosen: each pair's motors 0.19 m apart, back to back, cranks turned apart
     crank = 0.25: chosen: a 250 mm lever, the upper size of home rigs' cranks
     platform_radius = 0.5: chosen: the seat frame's joints 1 m across
     platform_half_angle = 0.12217304763960307: chosen: pairs 0.12 m apart, 60° off the base pairs: rods square to the cranks at neutral
     height = 0.45: chosen: neutral height of the upper joints above the crank shafts; rods 0.495 m
     crank_range = 1.3962634015954636: chosen: rad, ±80° of crank travel, short of the lever's dead centre
     effort = 200.0: chosen: N m, a 750 W servo through a 50:1 gearbox, peak
     velocity = 6.0: chosen: rad/s, 3000 rpm through the 50:1 gearbox
-->
<robot name="rotary-hexapod">
  <link name="base"/>
  <link name="top">  <!-- payload: seat, frame, pedals and a pilot, 200 kg (chosen), a 1.0 x 0.7 x 1.0 m box, CoM 0.45 m up -->
    <inertial>
      <origin xyz="0.0 0.0 -0.45" rpy="0 0 0"/>
      <mass value="200.0"/>
      <inertia ixx="25.0" ixy="0.0" ixz="0.0" iyy="33.0" iyz="0.0" izz="25.0"/>
    </inertial>
  </link>
  <!-- the platform's pose: x, y, z, roll, pitch, yaw (docs/mechanisms.md) -->
  <joint name="top_float" type="floating">
    <parent link="base"/>
    <child link="top"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <!-- leg 1: motor-driven crank, universal joint at its tip, rod (0.4947 m), ball at the platform -->
  <link name="leg1_crank">  <!-- chosen: a 250 mm steel lever of 1.8 kg, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.125 0.0" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0094" ixy="0.0" ixz="0.0" iyy="0.0003" iyz="0.0" izz="0.0094"/>
    </inertial>
  </link>
  <link name="leg1_cross"/>
  <link name="leg1_rod">  <!-- chosen: a 1.2 kg tube between two rod ends, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.0 0.24736404048175217" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.02447558740938317" ixy="0.0" ixz="0.0" iyy="0.02447558740938317" iyz="0.0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="leg1_motor" type="revolute">
    <parent link="base"/>
    <child link="leg1_crank"/>
    <origin xyz="0.5416442641567144 0.09550649771681169 0.45" rpy="0.0 -0.0 0.17453292519943295"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.3962634015954636" upper="1.3962634015954636" effort="200.0" velocity="6.0"/>
  </joint>
  <joint name="leg1_ua" type="revolute">
    <parent link="leg1_crank"/>
    <child link="leg1_cross"/>
    <origin xyz="0.0 0.25 0.0" rpy="-2.927037314279688 0.37382910559750054 0.07940941490943096"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <joint name="leg1_ub" type="revolute">
    <parent link="leg1_cross"/>
    <child link="leg1_rod"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <!-- leg 2: motor-driven crank, universal joint at its tip, rod (0.4947 m), ball at the platform -->
  <link name="leg2_crank">  <!-- chosen: a 250 mm steel lever of 1.8 kg, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.125 0.0" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0094" ixy="0.0" ixz="0.0" iyy="0.0003" iyz="0.0" izz="0.0094"/>
    </inertial>
  </link>
  <link name="leg2_cross"/>
  <link name="leg2_rod">  <!-- chosen: a 1.2 kg tube between two rod ends, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.0 0.24736404048175212" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.02447558740938316" ixy="0.0" ixz="0.0" iyy="0.02447558740938316" iyz="0.0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="leg2_motor" type="revolute">
    <parent link="base"/>
    <child link="leg2_crank"/>
    <origin xyz="0.5416442641567144 -0.09550649771681169 0.45" rpy="3.141592653589793 -0.0 -0.17453292519943295"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.3962634015954636" upper="1.3962634015954636" effort="200.0" velocity="6.0"/>
  </joint>
  <joint name="leg2_ua" type="revolute">
    <parent link="leg2_crank"/>
    <child link="leg2_cross"/>
    <origin xyz="0.0 0.25 0.0" rpy="-0.21455533931010481 -0.3738291055975002 0.07940941490943075"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <joint name="leg2_ub" type="revolute">
    <parent link="leg2_cross"/>
    <child link="leg2_rod"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <!-- leg 3: motor-driven crank, universal joint at its tip, rod (0.4947 m), ball at the platform -->
  <link name="leg3_crank">  <!-- chosen: a 250 mm steel lever of 1.8 kg, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.125 0.0" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0094" ixy="0.0" ixz="0.0" iyy="0.0003" iyz="0.0" izz="0.0094"/>
    </inertial>
  </link>
  <link name="leg3_cross"/>
  <link name="leg3_rod">  <!-- chosen: a 1.2 kg tube between two rod ends, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.0 0.24736404048175212" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.02447558740938316" ixy="0.0" ixz="0.0" iyy="0.02447558740938316" iyz="0.0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="leg3_motor" type="revolute">
    <parent link="base"/>
    <child link="leg3_crank"/>
    <origin xyz="-0.18811107882911768 -0.5168309414322497 0.45" rpy="0.0 -0.0 -1.9198621771937623"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.3962634015954636" upper="1.3962634015954636" effort="200.0" velocity="6.0"/>
  </joint>
  <joint name="leg3_ua" type="revolute">
    <parent link="leg3_crank"/>
    <child link="leg3_cross"/>
    <origin xyz="0.0 0.25 0.0" rpy="-2.9270373142796884 0.3738291055975004 0.07940941490943074"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <joint name="leg3_ub" type="revolute">
    <parent link="leg3_cross"/>
    <child link="leg3_rod"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <!-- leg 4: motor-driven crank, universal joint at its tip, rod (0.4947 m), ball at the platform -->
  <link name="leg4_crank">  <!-- chosen: a 250 mm steel lever of 1.8 kg, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.125 0.0" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0094" ixy="0.0" ixz="0.0" iyy="0.0003" iyz="0.0" izz="0.0094"/>
    </inertial>
  </link>
  <link name="leg4_cross"/>
  <link name="leg4_rod">  <!-- chosen: a 1.2 kg tube between two rod ends, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.0 0.24736404048175217" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.02447558740938317" ixy="0.0" ixz="0.0" iyy="0.02447558740938317" iyz="0.0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="leg4_motor" type="revolute">
    <parent link="base"/>
    <child link="leg4_crank"/>
    <origin xyz="-0.3535331853275965 -0.42132444371543815 0.45" rpy="-3.141592653589793 -0.0 -2.268928027592628"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.3962634015954636" upper="1.3962634015954636" effort="200.0" velocity="6.0"/>
  </joint>
  <joint name="leg4_ua" type="revolute">
    <parent link="leg4_crank"/>
    <child link="leg4_cross"/>
    <origin xyz="0.0 0.25 0.0" rpy="-0.21455533931010523 -0.3738291055975007 0.079409414909431"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <joint name="leg4_ub" type="revolute">
    <parent link="leg4_cross"/>
    <child link="leg4_rod"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <!-- leg 5: motor-driven crank, universal joint at its tip, rod (0.4947 m), ball at the platform -->
  <link name="leg5_crank">  <!-- chosen: a 250 mm steel lever of 1.8 kg, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.125 0.0" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0094" ixy="0.0" ixz="0.0" iyy="0.0003" iyz="0.0" izz="0.0094"/>
    </inertial>
  </link>
  <link name="leg5_cross"/>
  <link name="leg5_rod">  <!-- chosen: a 1.2 kg tube between two rod ends, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.0 0.24736404048175212" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.02447558740938316" ixy="0.0" ixz="0.0" iyy="0.02447558740938316" iyz="0.0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="leg5_motor" type="revolute">
    <parent link="base"/>
    <child link="leg5_crank"/>
    <origin xyz="-0.35353318532759676 0.42132444371543787 0.45" rpy="0.0 -0.0 2.2689280275926285"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.3962634015954636" upper="1.3962634015954636" effort="200.0" velocity="6.0"/>
  </joint>
  <joint name="leg5_ua" type="revolute">
    <parent link="leg5_crank"/>
    <child link="leg5_cross"/>
    <origin xyz="0.0 0.25 0.0" rpy="-2.9270373142796884 0.37382910559750027 0.07940941490943075"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <joint name="leg5_ub" type="revolute">
    <parent link="leg5_cross"/>
    <child link="leg5_rod"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <!-- leg 6: motor-driven crank, universal joint at its tip, rod (0.4947 m), ball at the platform -->
  <link name="leg6_crank">  <!-- chosen: a 250 mm steel lever of 1.8 kg, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.125 0.0" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0094" ixy="0.0" ixz="0.0" iyy="0.0003" iyz="0.0" izz="0.0094"/>
    </inertial>
  </link>
  <link name="leg6_cross"/>
  <link name="leg6_rod">  <!-- chosen: a 1.2 kg tube between two rod ends, CoM at mid-length, m L²/12 -->
    <inertial>
      <origin xyz="0.0 0.0 0.2473640404817521" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.024475587409383156" ixy="0.0" ixz="0.0" iyy="0.024475587409383156" iyz="0.0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="leg6_motor" type="revolute">
    <parent link="base"/>
    <child link="leg6_crank"/>
    <origin xyz="-0.18811107882911818 0.5168309414322495 0.45" rpy="-3.141592653589793 -0.0 1.9198621771937632"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.3962634015954636" upper="1.3962634015954636" effort="200.0" velocity="6.0"/>
  </joint>
  <joint name="leg6_ua" type="revolute">
    <parent link="leg6_crank"/>
    <child link="leg6_cross"/>
    <origin xyz="0.0 0.25 0.0" rpy="-0.2145553393101045 -0.3738291055975 0.07940941490943058"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
  <joint name="leg6_ub" type="revolute">
    <parent link="leg6_cross"/>
    <child link="leg6_rod"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.2" upper="1.2" effort="1000.0" velocity="20.0"/>
  </joint>
</robot>
