<!-- One Beckhoff XPlanar APS4322 tile: 0.24 m x 0.24 m, surface at z = 0 of its frame.
     The scene builder copies it once per True entry of the tile layout, into the one body of all tiles (a body per
     tile would cost every physics step a few percent: MuJoCo computes every body's pose, inertia and velocity). -->
<mujoco model="xplanar_tile">
  <worldbody>
    <!-- contype 1 = tiles; conaffinity: movers (2), MagBot parts (4), fingers (8), objects (16). -->
    <geom name="surface" type="box" size="0.1195 0.1195 0.025" pos="0 0 -0.025" contype="1" conaffinity="30"
          rgba="0.25 0.27 0.3 1"/>
  </worldbody>
</mujoco>
