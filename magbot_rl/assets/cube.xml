<!-- The paper's product: a 16 mm cube of 4 g, white lower half and red upper half. Frame at its centre. -->
<mujoco model="product_cube">
  <worldbody>
    <body name="cube">
      <freejoint name="cube"/>
      <!-- contype 16 = objects; conaffinity: tiles, movers, MagBot parts, fingers, objects. -->
      <geom name="white_half" type="box" size="0.008 0.008 0.004" pos="0 0 -0.004" mass="0.002" contype="16"
            conaffinity="31" condim="4" friction="1.0 0.01 0.001" solref="0.004 1" rgba="0.95 0.95 0.95 1"/>
      <geom name="red_half" type="box" size="0.008 0.008 0.004" pos="0 0 0.004" mass="0.002" contype="16"
            conaffinity="31" condim="4" friction="1.0 0.01 0.001" solref="0.004 1" rgba="0.85 0.1 0.1 1"/>
      <site name="centre" size="0.002"/>
    </body>
  </worldbody>
</mujoco>
