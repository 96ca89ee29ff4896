<!-- An example user object for poke-gym: a wooden wedge (density 600 kg/m^3, 0.173 kg) whose
     geometry is a mesh file next to this document. Load it with
     object_mjcf=poke_gym.sim.EXAMPLE_MESH_OBJECT (or this file's path). -->
<mujoco model="wedge">
  <compiler meshdir="."/>
  <asset>
    <mesh name="wedge" file="wedge.obj"/>
  </asset>
  <worldbody>
    <body name="wedge">
      <freejoint/>
      <geom name="wedge" type="mesh" mesh="wedge" density="600" friction="0.4"/>
    </body>
  </worldbody>
</mujoco>
