<?xml version="1.0"?>
<!-- The two planar fingers of Cutkosky & Wright, Section 5 and Figure C-1, written by
     graspin.hands.synthetic.planar_two_finger_urdf(width=0.05, tip_offset=0.03): prismatic a toward the
     object, prismatic b along its face, revolute c about z, tip r_f = 0.03 m in front of c; at q = 0
     the tips touch the faces x = -0.025 and x = +0.025 m of a rectangle centred on the palm. -->
<robot name="cutkosky_two_finger">
  <link name="palm"/>
  <joint name="left_mount" type="fixed">
    <parent link="palm"/><child link="left_base"/>
    <origin xyz="-0.055 0 0" rpy="0 0 0.0"/>
  </joint>
  <link name="left_base"/>
  <joint name="left_a" type="prismatic">
    <parent link="left_base"/><child link="left_a_link"/>
    <axis xyz="1 0 0"/><limit lower="-0.05" upper="0.05" effort="50" velocity="1"/>
  </joint>
  <link name="left_a_link"/>
  <joint name="left_b" type="prismatic">
    <parent link="left_a_link"/><child link="left_b_link"/>
    <axis xyz="0 1 0"/><limit lower="-0.05" upper="0.05" effort="50" velocity="1"/>
  </joint>
  <link name="left_b_link"/>
  <joint name="left_c" type="revolute">
    <parent link="left_b_link"/><child link="left_c_link"/>
    <axis xyz="0 0 1"/><limit lower="-1.57" upper="1.57" effort="5" velocity="1"/>
  </joint>
  <link name="left_c_link">
    <collision><origin xyz="0.015 0 0"/><geometry><box size="0.03 0.004 0.004"/></geometry></collision>
  </link>
  <joint name="left_tip_joint" type="fixed">
    <parent link="left_c_link"/><child link="left_tip"/>
    <origin xyz="0.03 0 0"/>
  </joint>
  <link name="left_tip">
    <collision><geometry><sphere radius="0.001"/></geometry></collision>
  </link>
  <joint name="right_mount" type="fixed">
    <parent link="palm"/><child link="right_base"/>
    <origin xyz="0.055 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <link name="right_base"/>
  <joint name="right_a" type="prismatic">
    <parent link="right_base"/><child link="right_a_link"/>
    <axis xyz="1 0 0"/><limit lower="-0.05" upper="0.05" effort="50" velocity="1"/>
  </joint>
  <link name="right_a_link"/>
  <joint name="right_b" type="prismatic">
    <parent link="right_a_link"/><child link="right_b_link"/>
    <axis xyz="0 1 0"/><limit lower="-0.05" upper="0.05" effort="50" velocity="1"/>
  </joint>
  <link name="right_b_link"/>
  <joint name="right_c" type="revolute">
    <parent link="right_b_link"/><child link="right_c_link"/>
    <axis xyz="0 0 1"/><limit lower="-1.57" upper="1.57" effort="5" velocity="1"/>
  </joint>
  <link name="right_c_link">
    <collision><origin xyz="0.015 0 0"/><geometry><box size="0.03 0.004 0.004"/></geometry></collision>
  </link>
  <joint name="right_tip_joint" type="fixed">
    <parent link="right_c_link"/><child link="right_tip"/>
    <origin xyz="0.03 0 0"/>
  </joint>
  <link name="right_tip">
    <collision><geometry><sphere radius="0.001"/></geometry></collision>
  </link>
</robot>
