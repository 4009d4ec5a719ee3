<!-- A static pedestal/platform standing on the tiles. The scene builder sets its footprint and height: the
     block's half sizes become (size_x / 2, size_y / 2, height / 2) and its top lies at the given height. -->
<mujoco model="pedestal">
  <worldbody>
    <body name="pedestal">
      <geom name="block" type="box" size="0.03 0.03 0.05" pos="0 0 0.05" contype="16" conaffinity="63"
            friction="1.0 0.01 0.001" rgba="0.3 0.45 0.7 1"/>
      <site name="top" pos="0 0 0.1" size="0.003"/>
    </body>
  </worldbody>
</mujoco>
