<!-- The Gripper MagBot (SPEC §3, §5): a passive closed-chain mechanism, 1.775 kg, with no motor of its own.

     Frame: the platform body sits at the gripper's alpha axis, x along the heading (mover 1 -> mover 2), mover 3
     on the -y side in default mode. Each leg hangs from the platform: link (revolute at the platform pivot) ->
     base (revolute at the mover pivot) -> gear (bearing about the mover's z axis). The scene builder welds each
     gear frame to the frame of its mover, which closes the chain, so the gear joint angle is the mover's yaw
     relative to the platform heading. Fixed tendons held at zero length are the gear train:
       gear1 = -s1 (alpha + beta),  gear2 = s2 (alpha - beta),  gear3 = s3 f + alpha,
     with the finger opening f the sum of the two finger drive slides (kept equal by a joint equality).
     The link bodies are modelled with zero joint angle = link vertical; reset poses set the real angles.
     Pads ride on stiff springs (the TPU fingers' compliance) with 4 mm of travel, so a grasp squeezes with at most
     4 N per pad while the commanded opening is 8 mm or more on the 16 mm cube; closed further, the pads sit on their
     stops and the lead screw squeezes the cube with kN, until the soft contacts and gear-train constraints give. -->
<mujoco model="gripper_magbot">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="magbot">
      <joint armature="0.0001" damping="0.002"/>
      <equality solref="0.002 1" solimp="0.99 0.999 0.001"/>
      <!-- contype 4 = the gripper's arm and palm; conaffinity: tiles (1), movers (2), gripper parts (4), objects (16),
           legs (32). The scene builder excludes a MagBot's own parts and movers from its contacts by explicit body
           pairs. -->
      <geom contype="4" conaffinity="55" rgba="0.85 0.85 0.8 1"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" mass="0" group="2"/>
      </default>
      <!-- contype 32 = legs (platform, links, bases); conaffinity: movers (2), gripper parts (4), pads (8), objects (16),
           legs (32), not the tiles: whatever the pose, a base box lies within its mover's footprint and 3 mm or more
           above its bottom face, which flies 1 mm above the tiles, and links and platform are higher still (4.0 mm
           least gap in tests/test_physics_cost.py), so the broadphase and narrowphase never test these pairs. -->
      <default class="leg">
        <geom contype="32" conaffinity="62"/>
        <default class="link">
          <geom type="capsule" size="0.007" rgba="0.9 0.45 0.1 1"/>
        </default>
      </default>
      <default class="pad">
        <!-- The pad's 4 mm travel on its spring ends at a hard stop: MuJoCo's default soft limit let a finger
             closing on the cube push the pad 7.7 mm. -->
        <joint type="slide" range="-0.001 0.004" stiffness="1000" damping="1" solreflimit="0.002 1"
               solimplimit="0.9999 0.9999 0.001"/>
        <!-- contype 8 = finger pads; conaffinity: tiles (1), movers (2), gripper parts (4), pads (8), objects (16),
             legs (32).
             Near-rigid contacts, as the pad's own parameters (priority 1: not mixed with the other geom's; its
             friction is the larger anyway): the compliance is the spring above, and MuJoCo's soft friction lets a
             held load creep at a rate that grows with (1 - impedance) and the time constant. Mixed with the cube's
             defaults a 0.2 kg payload sank 0.94 mm in 10 s; with these 0.03 mm. -->
        <geom type="box" contype="8" conaffinity="63" condim="4" friction="1.2 0.02 0.002" priority="1"
              solref="0.002 1" solimp="0.995 0.995 0.001" rgba="0.15 0.15 0.15 1"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="platform" pos="0 0 0.2" childclass="magbot">
      <freejoint name="platform"/>
      <geom name="platform" class="leg" type="box" size="0.08 0.075 0.012" pos="0 -0.01 -0.05" mass="0.62"/>
      <geom name="gear_housing" class="visual" type="cylinder" size="0.04 0.02" euler="0 1.5708 0"/>
      <site name="platform" size="0.005"/>

      <!-- Leg 1 (towards -x): pivots at (-x_t12, 0, -z_t12) on the platform and k12 below. -->
      <body name="link1" pos="-0.066 0 -0.0484">
        <joint name="link1" type="hinge" axis="0 1 0"/>
        <geom name="link1" class="link" fromto="0 0 0 0 0 -0.182" mass="0.09"/>
        <body name="base1" pos="0 0 -0.182">
          <joint name="base1" type="hinge" axis="0 1 0"/>
          <geom name="base1" class="leg" type="box" size="0.045 0.03 0.02" pos="-0.03 0 -0.034" mass="0.10"/>
          <body name="gear1" pos="-0.030 0 -0.05811">
            <joint name="gear1" type="hinge" axis="0 0 1"/>
            <geom name="gear1" class="visual" type="cylinder" size="0.03 0.002" pos="0 0 0.013" mass="0.05"
                  rgba="0.3 0.5 0.9 1"/>
            <site name="gear1" size="0.004"/>
          </body>
        </body>
      </body>

      <!-- Leg 2 (towards +x): mirror image of leg 1. -->
      <body name="link2" pos="0.066 0 -0.0484">
        <joint name="link2" type="hinge" axis="0 1 0"/>
        <geom name="link2" class="link" fromto="0 0 0 0 0 -0.182" mass="0.09"/>
        <body name="base2" pos="0 0 -0.182">
          <joint name="base2" type="hinge" axis="0 1 0"/>
          <geom name="base2" class="leg" type="box" size="0.045 0.03 0.02" pos="0.03 0 -0.034" mass="0.10"/>
          <body name="gear2" pos="0.030 0 -0.05811">
            <joint name="gear2" type="hinge" axis="0 0 1"/>
            <geom name="gear2" class="visual" type="cylinder" size="0.03 0.002" pos="0 0 0.013" mass="0.05"
                  rgba="0.3 0.5 0.9 1"/>
            <site name="gear2" size="0.004"/>
          </body>
        </body>
      </body>

      <!-- Leg 3 (towards -y): pivots at (0, -y_t3, -z_t3) on the platform and k3 below. -->
      <body name="link3" pos="0 -0.064 -0.0385">
        <joint name="link3" type="hinge" axis="1 0 0"/>
        <geom name="link3" class="link" fromto="0 0 0 0 0 -0.11386" mass="0.09"/>
        <body name="base3" pos="0 0 -0.11386">
          <joint name="base3" type="hinge" axis="1 0 0"/>
          <geom name="base3" class="leg" type="box" size="0.03 0.045 0.025" pos="0 -0.032 -0.04" mass="0.10"/>
          <body name="gear3" pos="0 -0.032 -0.06801">
            <joint name="gear3" type="hinge" axis="0 0 1"/>
            <geom name="gear3" class="visual" type="cylinder" size="0.03 0.002" pos="0 0 0.013" mass="0.05"
                  rgba="0.9 0.3 0.3 1"/>
            <site name="gear3" size="0.004"/>
          </body>
        </body>
      </body>

      <!-- Gripper: alpha about the heading axis, beta about the approach axis, gripper point n = 0.193 out. -->
      <body name="gripper_alpha">
        <joint name="alpha" type="hinge" axis="1 0 0" range="-3.19 0.05"/>
        <geom name="gripper_arm" type="capsule" fromto="0 0 0.03 0 0 0.16" size="0.012" mass="0.25"/>
        <body name="gripper_beta">
          <joint name="beta" type="hinge" axis="0 0 1"/>
          <geom name="palm" type="box" size="0.022 0.012 0.006" pos="0 0 0.178" mass="0.15"/>
          <site name="gripper" pos="0 0 0.193" size="0.003" rgba="0 1 0 1"/>
          <body name="finger_left" pos="0 0 0.193">
            <joint name="finger_left" type="slide" axis="-1 0 0" range="-0.0005 0.009"/>
            <geom name="finger_left" class="visual" type="box" size="0.002 0.006 0.004" pos="-0.004 0 -0.011"
                  mass="0.01"/>
            <body name="pad_left">
              <joint name="pad_left" class="pad" axis="-1 0 0"/>
              <geom name="pad_left" class="pad" size="0.0015 0.008 0.009" pos="-0.0015 0 0" mass="0.0075"/>
              <site name="pad_left" size="0.001"/>
            </body>
          </body>
          <body name="finger_right" pos="0 0 0.193">
            <joint name="finger_right" type="slide" axis="1 0 0" range="-0.0005 0.009"/>
            <geom name="finger_right" class="visual" type="box" size="0.002 0.006 0.004" pos="0.004 0 -0.011"
                  mass="0.01"/>
            <body name="pad_right">
              <joint name="pad_right" class="pad" axis="1 0 0"/>
              <geom name="pad_right" class="pad" size="0.0015 0.008 0.009" pos="0.0015 0 0" mass="0.0075"/>
              <site name="pad_right" size="0.001"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- gear train of mover 1: gear1 + s1 alpha + s1 beta = 0 -->
    <fixed name="gear_train1">
      <joint joint="gear1" coef="1"/>
      <joint joint="alpha" coef="0.9969"/>
      <joint joint="beta" coef="0.9969"/>
    </fixed>
    <!-- gear train of mover 2: gear2 - s2 alpha + s2 beta = 0 -->
    <fixed name="gear_train2">
      <joint joint="gear2" coef="1"/>
      <joint joint="alpha" coef="-0.9969"/>
      <joint joint="beta" coef="0.9969"/>
    </fixed>
    <!-- lead screw of mover 3: gear3 - alpha - s3 (left + right) = 0, s3 = -182.4376 deg/mm = -3184.1368 rad/m -->
    <fixed name="lead_screw">
      <joint joint="gear3" coef="1"/>
      <joint joint="alpha" coef="-1"/>
      <joint joint="finger_left" coef="3184.136799436"/>
      <joint joint="finger_right" coef="3184.136799436"/>
    </fixed>
  </tendon>

  <equality>
    <tendon name="gear_train1" class="magbot" tendon1="gear_train1"/>
    <tendon name="gear_train2" class="magbot" tendon1="gear_train2"/>
    <tendon name="lead_screw" class="magbot" tendon1="lead_screw"/>
    <joint name="fingers_symmetric" class="magbot" joint1="finger_left" joint2="finger_right"/>
  </equality>
</mujoco>
