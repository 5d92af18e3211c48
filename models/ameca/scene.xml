<mujoco model="ameca_head scene">
  <include file="ameca_head.xml"/>

  <statistic center="0.1 0 1.15" extent="0.45"/>

  <visual>
    <!-- Calm studio lighting: a weak headlight adds ambient; the key (shadows), fill and rim
         lights below do the shaping. Background: dark blue-grey gradient, plain floor. -->
    <headlight diffuse="0.12 0.12 0.13" ambient="0.15 0.16 0.18" specular="0 0 0"/>
    <rgba haze="0.13 0.16 0.21 1"/>
    <global azimuth="160" elevation="-10" offwidth="1920" offheight="1080"/>
    <quality shadowsize="4096"/>
    <map haze="0.6"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.20 0.24 0.30" rgb2="0.05 0.06 0.08"
             width="512" height="512"/>
    <material name="floor" rgba="0.10 0.12 0.15 1" specular="0" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="key" pos="1.5 0.6 2.2" dir="-1.45 -0.6 -1.0" cutoff="35" exponent="2"
           diffuse="0.68 0.67 0.65" specular="0.22 0.22 0.22" castshadow="true"/>
    <light name="fill" pos="1.2 -1.0 1.35" dir="-1.15 1.0 -0.15" cutoff="50" exponent="1"
           diffuse="0.30 0.31 0.35" specular="0.04 0.04 0.04" castshadow="false"/>
    <light name="rim" pos="-1.0 -0.55 1.75" dir="1.0 0.55 -0.5" cutoff="40" exponent="2"
           diffuse="0.45 0.47 0.52" specular="0.3 0.3 0.3" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="0" conaffinity="0"/>
    <camera name="face_front" pos="1.05 0 1.215" xyaxes="0 1 0 -0.025 0 1" fovy="22"/>
    <camera name="three_quarter" pos="0.73 0.523 1.27"
            xyaxes="-0.6157 0.788 0 -0.0463 -0.0362 0.9983" fovy="26"/>
    <camera name="profile" pos="0.02 0.85 1.22" xyaxes="-1 0 0 0 -0.006 1" fovy="26"/>
  </worldbody>
</mujoco>
