<!-- The paper's product: a 16 mm cube of 4 g, white lower half and red upper half. Frame at its centre. -->
<mujoco model="product_cube">
  <worldbody>
    <body name="cube">
      <freejoint name="cube"/>
      <!-- One box collides and carries the mass (the scene builder sets it); the two halves only show the colours.
           Two colliding halves, as before, gave each pad twice the contacts (four per half) for the same contact
           rectangle, and a grasp's constraint rows doubled (issue 13). Hidden in group 3: mujoco.viewer shows it.
           contype 16 = objects; conaffinity: tiles, movers, gripper parts, pads, objects, MagBot legs. -->
      <geom name="box" type="box" size="0.008 0.008 0.008" mass="0.004" contype="16" conaffinity="63" condim="4"
            friction="1.0 0.01 0.001" solref="0.004 1" group="3" rgba="0.5 0.5 0.5 0.3"/>
      <geom name="white_half" type="box" size="0.008 0.008 0.004" pos="0 0 -0.004" mass="0" contype="0"
            conaffinity="0" rgba="0.95 0.95 0.95 1"/>
      <geom name="red_half" type="box" size="0.008 0.008 0.004" pos="0 0 0.004" mass="0" contype="0"
            conaffinity="0" rgba="0.85 0.1 0.1 1"/>
      <site name="centre" size="0.002"/>
    </body>
  </worldbody>
</mujoco>
