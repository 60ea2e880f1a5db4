<!-- A three-finger gripper for graspin (no meshes): three fingers 120 degrees apart on a round
     palm, each with an abduction hinge and two flexion hinges, and a sphere fingertip of 10 mm.
     Negative flexion bends a finger toward the palm's axis. Effort limits [N m] in
     actuatorfrcrange (what torque_limits = "urdf" reads). -->
<mujoco model="three_finger">
  <compiler angle="radian"/>
  <default>
    <joint damping="0.1" actuatorfrcrange="-1.5 1.5"/>
    <geom rgba="0.7 0.7 0.7 1"/>
  </default>
  <worldbody>
    <body name="palm">
      <geom name="palm_disk" type="cylinder" size="0.05 0.01"/>
      <body name="f0_base" pos="0.04 0 0.01">
        <joint name="f0_abduct" type="hinge" axis="1 0 0" range="-0.5 0.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.05" size="0.008"/>
        <body name="f0_middle" pos="0 0 0.05">
          <joint name="f0_flex1" type="hinge" axis="0 1 0" range="-1.6 0.5"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.04" size="0.007"/>
          <body name="f0_distal" pos="0 0 0.04">
            <joint name="f0_flex2" type="hinge" axis="0 1 0" range="-1.6 0.5" actuatorfrcrange="-1 1"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.02" size="0.006"/>
            <body name="f0_tip" pos="0 0 0.03">
              <geom name="f0_tip_sphere" type="sphere" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
      <body name="f1_base" pos="-0.02 0.034641016 0.01" euler="0 0 2.0943951">
        <joint name="f1_abduct" type="hinge" axis="1 0 0" range="-0.5 0.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.05" size="0.008"/>
        <body name="f1_middle" pos="0 0 0.05">
          <joint name="f1_flex1" type="hinge" axis="0 1 0" range="-1.6 0.5"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.04" size="0.007"/>
          <body name="f1_distal" pos="0 0 0.04">
            <joint name="f1_flex2" type="hinge" axis="0 1 0" range="-1.6 0.5" actuatorfrcrange="-1 1"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.02" size="0.006"/>
            <body name="f1_tip" pos="0 0 0.03">
              <geom name="f1_tip_sphere" type="sphere" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
      <body name="f2_base" pos="-0.02 -0.034641016 0.01" euler="0 0 -2.0943951">
        <joint name="f2_abduct" type="hinge" axis="1 0 0" range="-0.5 0.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.05" size="0.008"/>
        <body name="f2_middle" pos="0 0 0.05">
          <joint name="f2_flex1" type="hinge" axis="0 1 0" range="-1.6 0.5"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.04" size="0.007"/>
          <body name="f2_distal" pos="0 0 0.04">
            <joint name="f2_flex2" type="hinge" axis="0 1 0" range="-1.6 0.5" actuatorfrcrange="-1 1"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.02" size="0.006"/>
            <body name="f2_tip" pos="0 0 0.03">
              <geom name="f2_tip_sphere" type="sphere" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
