<!-- A parallel gripper for graspin (no meshes): two fingers that slide along x on a palm bar
     and tilt about y at their base; sphere fingertips of 8 mm. Slide ranges [m], hinge ranges
     [rad]; effort limits [N, N m] in actuatorfrcrange. -->
<mujoco model="two_finger_slide">
  <compiler angle="radian"/>
  <worldbody>
    <body name="palm">
      <geom name="palm_bar" type="box" size="0.06 0.015 0.01"/>
      <body name="left_carriage" pos="-0.03 0 0.01">
        <joint name="left_slide" type="slide" axis="1 0 0" range="-0.025 0.025" actuatorfrcrange="-20 20"/>
        <geom type="box" size="0.008 0.01 0.005" pos="0 0 0.005"/>
        <body name="left_finger" pos="0 0 0.01">
          <joint name="left_tilt" type="hinge" axis="0 1 0" range="-0.6 0.6" actuatorfrcrange="-2 2"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.06" size="0.006"/>
          <body name="left_tip" pos="0 0 0.07">
            <geom name="left_tip_sphere" type="sphere" size="0.008"/>
          </body>
        </body>
      </body>
      <body name="right_carriage" pos="0.03 0 0.01">
        <joint name="right_slide" type="slide" axis="-1 0 0" range="-0.025 0.025" actuatorfrcrange="-20 20"/>
        <geom type="box" size="0.008 0.01 0.005" pos="0 0 0.005"/>
        <body name="right_finger" pos="0 0 0.01">
          <joint name="right_tilt" type="hinge" axis="0 -1 0" range="-0.6 0.6" actuatorfrcrange="-2 2"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.06" size="0.006"/>
          <body name="right_tip" pos="0 0 0.07">
            <geom name="right_tip_sphere" type="sphere" size="0.008"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
