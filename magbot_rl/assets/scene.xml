<mujoco model="magbot_scene">
  <compiler angle="radian"/>

  <option timestep="0.001" impratio="10" integrator="implicitfast" cone="elliptic">
    <flag autoreset="disable" island="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <default>
    <default class="tile0_0/main"/>
    <default class="tile0_1/main"/>
    <default class="tile0_2/main"/>
    <default class="tile1_0/main"/>
    <default class="tile1_1/main"/>
    <default class="tile1_2/main"/>
    <default class="tile2_0/main"/>
    <default class="tile2_1/main"/>
    <default class="tile2_2/main"/>
    <default class="tile3_0/main"/>
    <default class="tile3_1/main"/>
    <default class="tile3_2/main"/>
    <default class="mover0/main">
      <default class="mover0/mover">
        <joint actuatorgravcomp="true"/>
        <default class="mover0/mover_xy">
          <general forcerange="-100 100" biastype="affine" gainprm="100000" biasprm="0 -100000 -1000"/>
        </default>
        <default class="mover0/mover_z">
          <general forcerange="-100 100" biastype="affine" gainprm="100000" biasprm="0 -100000 -900"/>
        </default>
        <default class="mover0/mover_tilt">
          <general forcerange="-10 10" biastype="affine" gainprm="3000" biasprm="0 -3000 -6"/>
        </default>
        <default class="mover0/mover_yaw">
          <general forcerange="-5 5" biastype="affine" gainprm="1000" biasprm="0 -1000 -5"/>
        </default>
      </default>
    </default>
    <default class="mover1/main">
      <default class="mover1/mover">
        <joint actuatorgravcomp="true"/>
        <default class="mover1/mover_xy">
          <general forcerange="-100 100" biastype="affine" gainprm="100000" biasprm="0 -100000 -1000"/>
        </default>
        <default class="mover1/mover_z">
          <general forcerange="-100 100" biastype="affine" gainprm="100000" biasprm="0 -100000 -900"/>
        </default>
        <default class="mover1/mover_tilt">
          <general forcerange="-10 10" biastype="affine" gainprm="3000" biasprm="0 -3000 -6"/>
        </default>
        <default class="mover1/mover_yaw">
          <general forcerange="-5 5" biastype="affine" gainprm="1000" biasprm="0 -1000 -5"/>
        </default>
      </default>
    </default>
    <default class="mover2/main">
      <default class="mover2/mover">
        <joint actuatorgravcomp="true"/>
        <default class="mover2/mover_xy">
          <general forcerange="-100 100" biastype="affine" gainprm="100000" biasprm="0 -100000 -1000"/>
        </default>
        <default class="mover2/mover_z">
          <general forcerange="-100 100" biastype="affine" gainprm="100000" biasprm="0 -100000 -900"/>
        </default>
        <default class="mover2/mover_tilt">
          <general forcerange="-10 10" biastype="affine" gainprm="3000" biasprm="0 -3000 -6"/>
        </default>
        <default class="mover2/mover_yaw">
          <general forcerange="-5 5" biastype="affine" gainprm="1000" biasprm="0 -1000 -5"/>
        </default>
      </default>
    </default>
    <default class="magbot0/main">
      <default class="magbot0/magbot">
        <joint armature="0.0001" damping="0.002"/>
        <geom contype="4" conaffinity="55" rgba="0.85 0.85 0.8 1"/>

        <equality solref="0.002" solimp="0.99 0.999"/>
        <default class="magbot0/visual">
          <geom contype="0" conaffinity="0" group="2"/>
        </default>
        <default class="magbot0/leg">
          <geom contype="32" conaffinity="62"/>
          <default class="magbot0/link">
            <geom size="0.007 0 0" type="capsule" rgba="0.9 0.45 0.1 1"/>
          </default>
        </default>
        <default class="magbot0/pad">
          <joint type="slide" solreflimit="0.002" solimplimit="0.9999 0.9999" stiffness="1000" range="-0.001 0.004" damping="1"/>
          <geom type="box" contype="8" conaffinity="63" condim="4" priority="1" friction="1.2 0.02 0.002" solref="0.002" solimp="0.995 0.995" rgba="0.15 0.15 0.15 1"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <geom name="floor" size="0.96 0.72 0.01" pos="0.48 0.36 -0.06" type="plane" contype="0" conaffinity="0" rgba="0.12 0.12 0.14 1"/>
    <camera name="overview" quat="0.908665 0.417526 0 0" pos="0.48 -0.996 1.164"/>
    <light pos="0.48 0.36 2.5" diffuse="0.8 0.8 0.8"/>
    <body name="tiles">
      <geom name="tiles/block0" size="0.4795 0.3595 0.025" pos="0.48 0.36 -0.025" type="box" conaffinity="30" group="3" rgba="0 0 0 0"/>
      <frame pos="0.12 0.12 0">
        <geom name="tile0_0/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.12 0.36 0">
        <geom name="tile0_1/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.12 0.6 0">
        <geom name="tile0_2/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.36 0.12 0">
        <geom name="tile1_0/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.36 0.36 0">
        <geom name="tile1_1/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.36 0.6 0">
        <geom name="tile1_2/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.6 0.12 0">
        <geom name="tile2_0/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.6 0.36 0">
        <geom name="tile2_1/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.6 0.6 0">
        <geom name="tile2_2/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.84 0.12 0">
        <geom name="tile3_0/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.84 0.36 0">
        <geom name="tile3_1/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
      <frame pos="0.84 0.6 0">
        <geom name="tile3_2/surface" size="0.1195 0.1195 0.025" pos="0 0 -0.025" type="box" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
      </frame>
    </body>
    <body name="mover0/mover" childclass="mover0/mover" gravcomp="1">
      <joint name="mover0/x" type="slide" axis="1 0 0"/>
      <joint name="mover0/y" type="slide" axis="0 1 0"/>
      <joint name="mover0/z" type="slide"/>
      <joint name="mover0/alpha" axis="1 0 0"/>
      <joint name="mover0/beta" axis="0 1 0"/>
      <joint name="mover0/gamma"/>
      <geom name="mover0/shell" size="0.0775 0.0775 0.006" pos="0 0 0.006" type="box" contype="2" conaffinity="63" rgba="0.55 0.57 0.6 1" mass="1.26"/>
      <geom name="mover0/marker" size="0.01 0.03 0.0005" pos="0.05 0 0.0122" type="box" contype="0" conaffinity="0" rgba="0.9 0.6 0.1 1" mass="0"/>
      <site name="mover0/frame"/>
    </body>
    <body name="mover1/mover" childclass="mover1/mover" gravcomp="1">
      <joint name="mover1/x" type="slide" axis="1 0 0"/>
      <joint name="mover1/y" type="slide" axis="0 1 0"/>
      <joint name="mover1/z" type="slide"/>
      <joint name="mover1/alpha" axis="1 0 0"/>
      <joint name="mover1/beta" axis="0 1 0"/>
      <joint name="mover1/gamma"/>
      <geom name="mover1/shell" size="0.0775 0.0775 0.006" pos="0 0 0.006" type="box" contype="2" conaffinity="63" rgba="0.55 0.57 0.6 1" mass="1.26"/>
      <geom name="mover1/marker" size="0.01 0.03 0.0005" pos="0.05 0 0.0122" type="box" contype="0" conaffinity="0" rgba="0.9 0.6 0.1 1" mass="0"/>
      <site name="mover1/frame"/>
    </body>
    <body name="mover2/mover" childclass="mover2/mover" gravcomp="1">
      <joint name="mover2/x" type="slide" axis="1 0 0"/>
      <joint name="mover2/y" type="slide" axis="0 1 0"/>
      <joint name="mover2/z" type="slide"/>
      <joint name="mover2/alpha" axis="1 0 0"/>
      <joint name="mover2/beta" axis="0 1 0"/>
      <joint name="mover2/gamma"/>
      <geom name="mover2/shell" size="0.0775 0.0775 0.006" pos="0 0 0.006" type="box" contype="2" conaffinity="63" rgba="0.55 0.57 0.6 1" mass="1.26"/>
      <geom name="mover2/marker" size="0.01 0.03 0.0005" pos="0.05 0 0.0122" type="box" contype="0" conaffinity="0" rgba="0.9 0.6 0.1 1" mass="0"/>
      <site name="mover2/frame"/>
    </body>
    <body name="magbot0/platform" childclass="magbot0/magbot" pos="0 0 0.2">
      <joint name="magbot0/platform" type="free" armature="0" damping="0"/>
      <geom name="magbot0/platform" class="magbot0/leg" size="0.08 0.075 0.012" pos="0 -0.01 -0.05" type="box" mass="0.62"/>
      <geom name="magbot0/gear_housing" class="magbot0/visual" size="0.04 0.02" quat="0.707105 0 0.707108 0" type="cylinder" mass="0"/>
      <site name="magbot0/platform"/>
      <body name="magbot0/link1" pos="-0.066 0 -0.0484">
        <joint name="magbot0/link1" axis="0 1 0"/>
        <geom name="magbot0/link1" class="magbot0/link" size="0.007 0.091" pos="0 0 -0.091" mass="0.09"/>
        <body name="magbot0/base1" pos="0 0 -0.182">
          <joint name="magbot0/base1" axis="0 1 0"/>
          <geom name="magbot0/base1" class="magbot0/leg" size="0.045 0.03 0.02" pos="-0.03 0 -0.034" type="box" mass="0.1"/>
          <body name="magbot0/gear1" pos="-0.03 0 -0.05811">
            <joint name="magbot0/gear1"/>
            <geom name="magbot0/gear1" class="magbot0/visual" size="0.03 0.002" pos="0 0 0.013" type="cylinder" rgba="0.3 0.5 0.9 1" mass="0.05"/>
            <site name="magbot0/gear1" size="0.004"/>
          </body>
        </body>
      </body>
      <body name="magbot0/link2" pos="0.066 0 -0.0484">
        <joint name="magbot0/link2" axis="0 1 0"/>
        <geom name="magbot0/link2" class="magbot0/link" size="0.007 0.091" pos="0 0 -0.091" mass="0.09"/>
        <body name="magbot0/base2" pos="0 0 -0.182">
          <joint name="magbot0/base2" axis="0 1 0"/>
          <geom name="magbot0/base2" class="magbot0/leg" size="0.045 0.03 0.02" pos="0.03 0 -0.034" type="box" mass="0.1"/>
          <body name="magbot0/gear2" pos="0.03 0 -0.05811">
            <joint name="magbot0/gear2"/>
            <geom name="magbot0/gear2" class="magbot0/visual" size="0.03 0.002" pos="0 0 0.013" type="cylinder" rgba="0.3 0.5 0.9 1" mass="0.05"/>
            <site name="magbot0/gear2" size="0.004"/>
          </body>
        </body>
      </body>
      <body name="magbot0/link3" pos="0 -0.064 -0.0385">
        <joint name="magbot0/link3" axis="1 0 0"/>
        <geom name="magbot0/link3" class="magbot0/link" size="0.007 0.05693" pos="0 0 -0.05693" mass="0.09"/>
        <body name="magbot0/base3" pos="0 0 -0.11386">
          <joint name="magbot0/base3" axis="1 0 0"/>
          <geom name="magbot0/base3" class="magbot0/leg" size="0.03 0.045 0.025" pos="0 -0.032 -0.04" type="box" mass="0.1"/>
          <body name="magbot0/gear3" pos="0 -0.032 -0.06801">
            <joint name="magbot0/gear3"/>
            <geom name="magbot0/gear3" class="magbot0/visual" size="0.03 0.002" pos="0 0 0.013" type="cylinder" rgba="0.9 0.3 0.3 1" mass="0.05"/>
            <site name="magbot0/gear3" size="0.004"/>
          </body>
        </body>
      </body>
      <body name="magbot0/gripper_alpha">
        <joint name="magbot0/alpha" range="-3.19 0.05" axis="1 0 0"/>
        <geom name="magbot0/gripper_arm" size="0.012 0.065" pos="0 0 0.095" quat="0 1 0 0" type="capsule" mass="0.25"/>
        <body name="magbot0/gripper_beta">
          <joint name="magbot0/beta"/>
          <geom name="magbot0/palm" size="0.022 0.012 0.006" pos="0 0 0.178" type="box" mass="0.15"/>
          <site name="magbot0/gripper" size="0.003" pos="0 0 0.193" rgba="0 1 0 1"/>
          <body name="magbot0/finger_left" pos="0 0 0.193">
            <joint name="magbot0/finger_left" type="slide" range="-0.0005 0.009" axis="-1 0 0"/>
            <geom name="magbot0/finger_left" class="magbot0/visual" size="0.002 0.006 0.004" pos="-0.004 0 -0.011" type="box" mass="0.01"/>
            <body name="magbot0/pad_left">
              <joint name="magbot0/pad_left" class="magbot0/pad" axis="-1 0 0"/>
              <geom name="magbot0/pad_left" class="magbot0/pad" size="0.0015 0.008 0.009" pos="-0.0015 0 0" mass="0.0075"/>
              <site name="magbot0/pad_left" size="0.001"/>
            </body>
          </body>
          <body name="magbot0/finger_right" pos="0 0 0.193">
            <joint name="magbot0/finger_right" type="slide" range="-0.0005 0.009" axis="1 0 0"/>
            <geom name="magbot0/finger_right" class="magbot0/visual" size="0.002 0.006 0.004" pos="0.004 0 -0.011" type="box" mass="0.01"/>
            <body name="magbot0/pad_right">
              <joint name="magbot0/pad_right" class="magbot0/pad" axis="1 0 0"/>
              <geom name="magbot0/pad_right" class="magbot0/pad" size="0.0015 0.008 0.009" pos="0.0015 0 0" mass="0.0075"/>
              <site name="magbot0/pad_right" size="0.001"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="magbot0/platform" body2="magbot0/link1"/>
    <exclude body1="magbot0/platform" body2="magbot0/base1"/>
    <exclude body1="magbot0/platform" body2="magbot0/gear1"/>
    <exclude body1="magbot0/platform" body2="magbot0/link2"/>
    <exclude body1="magbot0/platform" body2="magbot0/base2"/>
    <exclude body1="magbot0/platform" body2="magbot0/gear2"/>
    <exclude body1="magbot0/platform" body2="magbot0/link3"/>
    <exclude body1="magbot0/platform" body2="magbot0/base3"/>
    <exclude body1="magbot0/platform" body2="magbot0/gear3"/>
    <exclude body1="magbot0/platform" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/platform" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/platform" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/platform" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/platform" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/platform" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/platform"/>
    <exclude body1="mover1/mover" body2="magbot0/platform"/>
    <exclude body1="mover2/mover" body2="magbot0/platform"/>
    <exclude body1="magbot0/link1" body2="magbot0/base1"/>
    <exclude body1="magbot0/link1" body2="magbot0/gear1"/>
    <exclude body1="magbot0/link1" body2="magbot0/link2"/>
    <exclude body1="magbot0/link1" body2="magbot0/base2"/>
    <exclude body1="magbot0/link1" body2="magbot0/gear2"/>
    <exclude body1="magbot0/link1" body2="magbot0/link3"/>
    <exclude body1="magbot0/link1" body2="magbot0/base3"/>
    <exclude body1="magbot0/link1" body2="magbot0/gear3"/>
    <exclude body1="magbot0/link1" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/link1" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/link1" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/link1" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/link1" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/link1" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/link1"/>
    <exclude body1="mover1/mover" body2="magbot0/link1"/>
    <exclude body1="mover2/mover" body2="magbot0/link1"/>
    <exclude body1="magbot0/base1" body2="magbot0/gear1"/>
    <exclude body1="magbot0/base1" body2="magbot0/link2"/>
    <exclude body1="magbot0/base1" body2="magbot0/base2"/>
    <exclude body1="magbot0/base1" body2="magbot0/gear2"/>
    <exclude body1="magbot0/base1" body2="magbot0/link3"/>
    <exclude body1="magbot0/base1" body2="magbot0/base3"/>
    <exclude body1="magbot0/base1" body2="magbot0/gear3"/>
    <exclude body1="magbot0/base1" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/base1" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/base1" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/base1" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/base1" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/base1" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/base1"/>
    <exclude body1="mover1/mover" body2="magbot0/base1"/>
    <exclude body1="mover2/mover" body2="magbot0/base1"/>
    <exclude body1="magbot0/gear1" body2="magbot0/link2"/>
    <exclude body1="magbot0/gear1" body2="magbot0/base2"/>
    <exclude body1="magbot0/gear1" body2="magbot0/gear2"/>
    <exclude body1="magbot0/gear1" body2="magbot0/link3"/>
    <exclude body1="magbot0/gear1" body2="magbot0/base3"/>
    <exclude body1="magbot0/gear1" body2="magbot0/gear3"/>
    <exclude body1="magbot0/gear1" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/gear1" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/gear1" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/gear1" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/gear1" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/gear1" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/gear1"/>
    <exclude body1="mover1/mover" body2="magbot0/gear1"/>
    <exclude body1="mover2/mover" body2="magbot0/gear1"/>
    <exclude body1="magbot0/link2" body2="magbot0/base2"/>
    <exclude body1="magbot0/link2" body2="magbot0/gear2"/>
    <exclude body1="magbot0/link2" body2="magbot0/link3"/>
    <exclude body1="magbot0/link2" body2="magbot0/base3"/>
    <exclude body1="magbot0/link2" body2="magbot0/gear3"/>
    <exclude body1="magbot0/link2" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/link2" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/link2" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/link2" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/link2" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/link2" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/link2"/>
    <exclude body1="mover1/mover" body2="magbot0/link2"/>
    <exclude body1="mover2/mover" body2="magbot0/link2"/>
    <exclude body1="magbot0/base2" body2="magbot0/gear2"/>
    <exclude body1="magbot0/base2" body2="magbot0/link3"/>
    <exclude body1="magbot0/base2" body2="magbot0/base3"/>
    <exclude body1="magbot0/base2" body2="magbot0/gear3"/>
    <exclude body1="magbot0/base2" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/base2" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/base2" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/base2" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/base2" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/base2" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/base2"/>
    <exclude body1="mover1/mover" body2="magbot0/base2"/>
    <exclude body1="mover2/mover" body2="magbot0/base2"/>
    <exclude body1="magbot0/gear2" body2="magbot0/link3"/>
    <exclude body1="magbot0/gear2" body2="magbot0/base3"/>
    <exclude body1="magbot0/gear2" body2="magbot0/gear3"/>
    <exclude body1="magbot0/gear2" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/gear2" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/gear2" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/gear2" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/gear2" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/gear2" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/gear2"/>
    <exclude body1="mover1/mover" body2="magbot0/gear2"/>
    <exclude body1="mover2/mover" body2="magbot0/gear2"/>
    <exclude body1="magbot0/link3" body2="magbot0/base3"/>
    <exclude body1="magbot0/link3" body2="magbot0/gear3"/>
    <exclude body1="magbot0/link3" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/link3" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/link3" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/link3" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/link3" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/link3" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/link3"/>
    <exclude body1="mover1/mover" body2="magbot0/link3"/>
    <exclude body1="mover2/mover" body2="magbot0/link3"/>
    <exclude body1="magbot0/base3" body2="magbot0/gear3"/>
    <exclude body1="magbot0/base3" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/base3" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/base3" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/base3" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/base3" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/base3" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/base3"/>
    <exclude body1="mover1/mover" body2="magbot0/base3"/>
    <exclude body1="mover2/mover" body2="magbot0/base3"/>
    <exclude body1="magbot0/gear3" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/gear3" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/gear3" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/gear3" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/gear3" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/gear3" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/gear3"/>
    <exclude body1="mover1/mover" body2="magbot0/gear3"/>
    <exclude body1="mover2/mover" body2="magbot0/gear3"/>
    <exclude body1="magbot0/gripper_alpha" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/gripper_alpha" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/gripper_alpha" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/gripper_alpha" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/gripper_alpha" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/gripper_alpha"/>
    <exclude body1="mover1/mover" body2="magbot0/gripper_alpha"/>
    <exclude body1="mover2/mover" body2="magbot0/gripper_alpha"/>
    <exclude body1="magbot0/gripper_beta" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/gripper_beta" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/gripper_beta" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/gripper_beta" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/gripper_beta"/>
    <exclude body1="mover1/mover" body2="magbot0/gripper_beta"/>
    <exclude body1="mover2/mover" body2="magbot0/gripper_beta"/>
    <exclude body1="magbot0/finger_left" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/finger_left" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/finger_left" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/finger_left"/>
    <exclude body1="mover1/mover" body2="magbot0/finger_left"/>
    <exclude body1="mover2/mover" body2="magbot0/finger_left"/>
    <exclude body1="magbot0/pad_left" body2="magbot0/finger_right"/>
    <exclude body1="magbot0/pad_left" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/pad_left"/>
    <exclude body1="mover1/mover" body2="magbot0/pad_left"/>
    <exclude body1="mover2/mover" body2="magbot0/pad_left"/>
    <exclude body1="magbot0/finger_right" body2="magbot0/pad_right"/>
    <exclude body1="mover0/mover" body2="magbot0/finger_right"/>
    <exclude body1="mover1/mover" body2="magbot0/finger_right"/>
    <exclude body1="mover2/mover" body2="magbot0/finger_right"/>
    <exclude body1="mover0/mover" body2="magbot0/pad_right"/>
    <exclude body1="mover1/mover" body2="magbot0/pad_right"/>
    <exclude body1="mover2/mover" body2="magbot0/pad_right"/>
  </contact>

  <tendon>
    <fixed name="magbot0/gear_train1" springlength="0">
      <joint joint="magbot0/gear1" coef="1"/>
      <joint joint="magbot0/alpha" coef="0.9969"/>
      <joint joint="magbot0/beta" coef="0.9969"/>
    </fixed>
    <fixed name="magbot0/gear_train2" springlength="0">
      <joint joint="magbot0/gear2" coef="1"/>
      <joint joint="magbot0/alpha" coef="-0.9969"/>
      <joint joint="magbot0/beta" coef="0.9969"/>
    </fixed>
    <fixed name="magbot0/lead_screw" springlength="0">
      <joint joint="magbot0/gear3" coef="1"/>
      <joint joint="magbot0/alpha" coef="-1"/>
      <joint joint="magbot0/finger_left" coef="3184.14"/>
      <joint joint="magbot0/finger_right" coef="3184.14"/>
    </fixed>
  </tendon>

  <equality>

    <tendon name="magbot0/gear_train1" class="magbot0/magbot" tendon1="magbot0/gear_train1"/>

    <tendon name="magbot0/gear_train2" class="magbot0/magbot" tendon1="magbot0/gear_train2"/>

    <tendon name="magbot0/lead_screw" class="magbot0/magbot" tendon1="magbot0/lead_screw"/>
    <joint name="magbot0/fingers_symmetric" class="magbot0/magbot" joint1="magbot0/finger_left" joint2="magbot0/finger_right"/>
    <weld name="magbot0/bearing1" site1="magbot0/gear1" site2="mover0/frame" solref="0.002" solimp="0.99 0.999"/>
    <weld name="magbot0/bearing2" site1="magbot0/gear2" site2="mover1/frame" solref="0.002" solimp="0.99 0.999"/>
    <weld name="magbot0/bearing3" site1="magbot0/gear3" site2="mover2/frame" solref="0.002" solimp="0.99 0.999"/>
  </equality>

  <actuator>
    <general name="mover0/x" class="mover0/mover_xy" joint="mover0/x"/>
    <general name="mover0/y" class="mover0/mover_xy" joint="mover0/y"/>
    <general name="mover0/z" class="mover0/mover_z" joint="mover0/z"/>
    <general name="mover0/alpha" class="mover0/mover_tilt" joint="mover0/alpha"/>
    <general name="mover0/beta" class="mover0/mover_tilt" joint="mover0/beta"/>
    <general name="mover0/gamma" class="mover0/mover_yaw" joint="mover0/gamma"/>
    <general name="mover1/x" class="mover1/mover_xy" joint="mover1/x"/>
    <general name="mover1/y" class="mover1/mover_xy" joint="mover1/y"/>
    <general name="mover1/z" class="mover1/mover_z" joint="mover1/z"/>
    <general name="mover1/alpha" class="mover1/mover_tilt" joint="mover1/alpha"/>
    <general name="mover1/beta" class="mover1/mover_tilt" joint="mover1/beta"/>
    <general name="mover1/gamma" class="mover1/mover_yaw" joint="mover1/gamma"/>
    <general name="mover2/x" class="mover2/mover_xy" joint="mover2/x"/>
    <general name="mover2/y" class="mover2/mover_xy" joint="mover2/y"/>
    <general name="mover2/z" class="mover2/mover_z" joint="mover2/z"/>
    <general name="mover2/alpha" class="mover2/mover_tilt" joint="mover2/alpha"/>
    <general name="mover2/beta" class="mover2/mover_tilt" joint="mover2/beta"/>
    <general name="mover2/gamma" class="mover2/mover_yaw" joint="mover2/gamma"/>
  </actuator>

  <sensor>
    <contact body1="mover0/mover" name="contact/mover0"/>
    <contact body1="mover1/mover" name="contact/mover1"/>
    <contact body1="mover2/mover" name="contact/mover2"/>
    <contact subtree1="magbot0/platform" name="contact/magbot0"/>
  </sensor>
</mujoco>
