<mujoco model="ameca_head scene">
  <include file="ameca_head.xml"/>

  <statistic center="0.1 0 1.15" extent="0.45"/>

  <visual>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.25 0.25 0.25" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="160" elevation="-10" offwidth="1920" offheight="1080"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.35 0.4 0.45" rgb2="0.08 0.09 0.1"
             width="512" height="512"/>
    <texture type="2d" name="floor" builtin="checker" mark="edge" rgb1="0.3 0.32 0.34"
             rgb2="0.22 0.24 0.26" markrgb="0.6 0.6 0.6" width="300" height="300"/>
    <material name="floor" texture="floor" texuniform="true" texrepeat="5 5" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="key" pos="1.2 0.6 2.2" dir="-0.6 -0.3 -0.75" directional="false"
           diffuse="0.7 0.7 0.7" specular="0.3 0.3 0.3" castshadow="true"/>
    <light name="fill" pos="1.0 -1.0 1.6" dir="-0.6 0.6 -0.4" diffuse="0.3 0.3 0.32"
           specular="0 0 0" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="0" conaffinity="0"/>
    <camera name="face_front" pos="0.75 0 1.17" xyaxes="0 1 0 -0.08 0 1" fovy="28"/>
    <camera name="three_quarter" pos="0.62 0.42 1.22" xyaxes="-0.56 0.83 0 -0.1 -0.07 1" fovy="32"/>
    <camera name="profile" pos="0.1 0.8 1.15" xyaxes="-1 0 0 0 0 1" fovy="32"/>
  </worldbody>
</mujoco>
