<!-- An example user object for poke-gym in primitive geoms: a desk-lamp base, a heavy steel
     disc (r 4.5 cm) under a light plastic column (r 1 cm) that stands off the disc's centre,
     so the centre of mass is not under the marker. Load it with
     object_mjcf=poke_gym.sim.EXAMPLE_OBJECTS["lamp"] (or this file's path). -->
<body name="lamp">
  <geom name="base" type="cylinder" size="0.045 0.008" pos="0 0 0.008" density="7800"
        friction="0.3"/>
  <geom name="column" type="cylinder" size="0.010 0.035" pos="0.02 0.01 0.051" density="1200"
        friction="0.3"/>
  <site name="marker" pos="0.02 0.01 0.086"/>
</body>
