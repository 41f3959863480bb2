<!-- wmr scene: the robot of robot.xml on a flat floor, with a light and two cameras.
     The same world is built in Python by wmr.model.build_scene (which also adds paths, ramps,
     low-friction patches and obstacles). -->
<mujoco model="wmr scene">
  <include file="robot.xml"/>

  <statistic center="0 0 0.1" extent="1.0"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="2 2" reflectance="0.2"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 5" dir="0 0 -1" directional="true"/>
    <!-- floor: 20 m x 20 m (half sizes 10 10), friction 1 (the tyres' priority decides anyway). -->
    <geom name="floor" type="plane" size="10 10 0.05" material="groundplane" friction="1 0 0"/>
    <!-- track: follows the robot's centre of mass (world subtree COM = the robot) smoothly. -->
    <camera name="track" mode="trackcom" pos="-1.6 -1.6 1.2" xyaxes="1 -1 0 0.4 0.4 1"/>
    <!-- top: fixed, looking straight down on the origin; 10 m high, fovy 60: ~11.5 m square. -->
    <camera name="top" mode="fixed" pos="0 0 10" xyaxes="1 0 0 0 1 0" fovy="60"/>
  </worldbody>
</mujoco>
