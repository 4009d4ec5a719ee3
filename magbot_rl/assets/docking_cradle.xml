<!-- One cradle of a docking station: it holds a Gripper MagBot's leg by the docking component on top of a mover
     (the paper's spring-loaded pins), so that the mover underneath can leave. Frame origin: where the mover's frame
     is when it carries the leg (the centre of its bottom face). The scene builder places three per station and a
     weld from each leg's gear site to its cradle's "hold" site, active while the MagBot is docked. The fork and
     the post are drawn only (no collision geometry): a mover drives out from under its leg, which the simulation
     models as the weld changing hands, not as contacts. -->
<mujoco model="docking_cradle">
  <worldbody>
    <body name="cradle">
      <site name="hold" pos="0 0 0" size="0.004"/>
      <geom name="fork" type="box" size="0.05 0.006 0.003" pos="0 0 0.075" contype="0" conaffinity="0" mass="0"
            rgba="0.75 0.55 0.2 1"/>
      <geom name="post" type="cylinder" size="0.006 0.04" pos="0.09 0 0.04" contype="0" conaffinity="0" mass="0"
            rgba="0.75 0.55 0.2 1"/>
      <geom name="arm" type="box" size="0.02 0.006 0.003" pos="0.07 0 0.075" contype="0" conaffinity="0" mass="0"
            rgba="0.75 0.55 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
