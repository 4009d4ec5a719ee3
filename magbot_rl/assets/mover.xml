<!-- One Beckhoff XPlanar APM4330 mover (0.155 m x 0.155 m x 0.012 m, 1.26 kg), levitated and driven in six
     DoF by position controllers with force/torque limits, as the MagLev low-level controller does.
     Frame origin: centre of the mover's bottom face. Joint order x, y, z, alpha, beta, gamma; gamma is
     multi-turn (never wrapped). Each actuator applies kp * (ctrl - q) - kv * qdot, so the controller sets
     ctrl = q_ref + (kv / kp) * qdot_ref to feed the reference velocity forward. -->
<mujoco model="xplanar_mover">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="mover">
      <joint armature="0.0" damping="0.0" actuatorgravcomp="true"/>
      <default class="mover_xy">
        <general biastype="affine" gainprm="100000" biasprm="0 -100000 -1000" forcerange="-100 100"/>
      </default>
      <default class="mover_z">
        <general biastype="affine" gainprm="100000" biasprm="0 -100000 -900" forcerange="-100 100"/>
      </default>
      <default class="mover_tilt">
        <general biastype="affine" gainprm="3000" biasprm="0 -3000 -6" forcerange="-10 10"/>
      </default>
      <default class="mover_yaw">
        <general biastype="affine" gainprm="1000" biasprm="0 -1000 -5" forcerange="-5 5"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="mover" childclass="mover" gravcomp="1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="alpha" type="hinge" axis="1 0 0"/>
      <joint name="beta" type="hinge" axis="0 1 0"/>
      <joint name="gamma" type="hinge" axis="0 0 1"/>
      <!-- contype 2 = movers; conaffinity: tiles (1), movers (2), gripper parts (4), pads (8), objects (16), MagBot
           legs (32). -->
      <geom name="shell" type="box" size="0.0775 0.0775 0.006" pos="0 0 0.006" mass="1.26" contype="2"
            conaffinity="63" rgba="0.55 0.57 0.6 1"/>
      <geom name="marker" type="box" size="0.01 0.03 0.0005" pos="0.05 0 0.0122" contype="0" conaffinity="0"
            mass="0" rgba="0.9 0.6 0.1 1"/>
      <site name="frame" pos="0 0 0" size="0.005"/>
    </body>
  </worldbody>
  <actuator>
    <general name="x" class="mover_xy" joint="x"/>
    <general name="y" class="mover_xy" joint="y"/>
    <general name="z" class="mover_z" joint="z"/>
    <general name="alpha" class="mover_tilt" joint="alpha"/>
    <general name="beta" class="mover_tilt" joint="beta"/>
    <general name="gamma" class="mover_yaw" joint="gamma"/>
  </actuator>
</mujoco>
