<mujoco model="interview_room">
  <compiler angle="radian"/>

  <option integrator="implicitfast"/>

  <statistic extent="1.6" center="0.55 0 1"/>

  <visual>
    <global elevation="-12" offwidth="1920" offheight="1080"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.22 0.21 0.2" diffuse="0.1 0.1 0.1" specular="0 0 0"/>
  </visual>

  <default>
    <default class="ameca">
      <joint limited="true"/>
      <geom type="ellipsoid" contype="0" conaffinity="0" group="2" density="0" material="skin"/>
      <site size="0.002 0.005 0.005" group="4"/>
      <default class="neck">
        <joint armature="0.08" damping="0.5"/>
        <general forcerange="-12 12" input="pos" biastype="affine" gainprm="150" biasprm="0 -150 -6"/>
      </default>
      <default class="eye">
        <joint armature="0.0002" damping="0.002"/>
        <general forcerange="-0.6 0.6" input="pos" biastype="affine" gainprm="3" biasprm="0 -3 -0.05"/>
      </default>
      <default class="lid">
        <joint armature="5e-05" damping="0.0005" axis="0 1 0"/>
        <general forcerange="-0.3 0.3" input="pos" biastype="affine" gainprm="1.5" biasprm="0 -1.5 -0.02"/>
      </default>
      <default class="brow">
        <joint armature="0.0001" damping="0.002" axis="0 1 0"/>
        <general forcerange="-0.3 0.3" input="pos" biastype="affine" biasprm="0 -1 -0.02"/>
      </default>
      <default class="jaw">
        <joint armature="0.001" damping="0.01"/>
        <general forcerange="-2 2" input="pos" biastype="affine" gainprm="8" biasprm="0 -8 -0.2"/>
      </default>
      <default class="lip">
        <joint armature="0.0001" damping="0.002"/>
        <general forcerange="-0.3 0.3" input="pos" biastype="affine" biasprm="0 -1 -0.02"/>
      </default>
      <default class="nose">
        <joint armature="0.0001" damping="0.002" axis="0 1 0"/>
        <general forcerange="-0.3 0.3" input="pos" biastype="affine" biasprm="0 -1 -0.02"/>
      </default>
    </default>
    <default class="patient">
      <joint armature="0.01" damping="2" limited="true"/>
      <geom contype="0" conaffinity="0" group="2" density="0"/>
      <default class="patient_eye">
        <joint armature="0.0001" damping="0.01"/>
      </default>
    </default>
  </default>

  <asset>
    <texture type="skybox" colorspace="auto" name="room_sky" builtin="gradient" rgb1="0.55 0.53 0.5" rgb2="0.25 0.24 0.23" width="256" height="1536"/>
    <texture type="2d" colorspace="auto" name="room_floor_tex" builtin="checker" rgb1="0.42 0.31 0.22" rgb2="0.38 0.28 0.2" width="256" height="256"/>
    <texture type="2d" colorspace="linear" name="patient_face" file="patient/face.png"/>
    <material name="room_floor" texture="room_floor_tex" texrepeat="6 6" specular="0.1" reflectance="0.05"/>
    <material name="room_wall" specular="0" shininess="0.3" rgba="0.72 0.7 0.64 1"/>
    <material name="room_wall_accent" specular="0" shininess="0.3" rgba="0.47 0.55 0.52 1"/>
    <material name="room_rug" specular="0" shininess="0.3" rgba="0.46 0.3 0.26 1"/>
    <material name="room_wood" specular="0.2" shininess="0.3" rgba="0.45 0.31 0.2 1"/>
    <material name="room_fabric" specular="0.05" shininess="0.3" rgba="0.3 0.33 0.38 1"/>
    <material name="room_metal" specular="0.4" shininess="0.3" rgba="0.2 0.21 0.23 1"/>
    <material name="room_leaf" specular="0.1" shininess="0.3" rgba="0.25 0.45 0.25 1"/>
    <material name="room_pot" specular="0.1" shininess="0.3" rgba="0.62 0.44 0.33 1"/>
    <material name="room_frame" specular="0.2" shininess="0.3" rgba="0.12 0.12 0.13 1"/>
    <material name="room_art" specular="0" shininess="0.3" rgba="0.62 0.72 0.8 1"/>
    <material name="room_cup" specular="0.4" shininess="0.3" rgba="0.9 0.9 0.88 1"/>
    <material name="skin" specular="0.18" shininess="0.3" rgba="0.7 0.73 0.78 1"/>
    <material name="skin_dark" specular="0.15" shininess="0.3" rgba="0.5 0.52 0.56 1"/>
    <material name="shell" specular="0.3" rgba="0.36 0.38 0.41 1"/>
    <material name="body_shell" specular="0.3" rgba="0.5 0.52 0.55 1"/>
    <material name="mech" specular="0.35" shininess="0.6" rgba="0.16 0.17 0.19 1"/>
    <material name="metal" shininess="0.7" rgba="0.3 0.31 0.33 1"/>
    <material name="socket" specular="0.1" rgba="0.1 0.1 0.11 1"/>
    <material name="sclera" specular="0.4" shininess="0.8" rgba="0.86 0.86 0.84 1"/>
    <material name="iris" shininess="0.9" rgba="0.3 0.5 0.66 1"/>
    <material name="pupil" specular="0.6" shininess="0.9" rgba="0.02 0.02 0.03 1"/>
    <material name="lid" specular="0.2" shininess="0.3" rgba="0.66 0.69 0.73 1"/>
    <material name="brow" specular="0.1" rgba="0.26 0.27 0.3 1"/>
    <material name="lip" specular="0.12" shininess="0.35" rgba="0.55 0.55 0.6 1"/>
    <material name="mouth" specular="0.05" rgba="0.09 0.06 0.06 1"/>
    <material name="teeth" specular="0.3" shininess="0.6" rgba="0.8 0.8 0.78 1"/>
    <material name="patient_skin" texture="patient_face" specular="0.12" shininess="0.25" rgba="0.87 0.7 0.6 1"/>
    <material name="patient_skin_plain" specular="0.12" shininess="0.25" rgba="0.87 0.7 0.6 1"/>
    <material name="patient_hair" specular="0.25" shininess="0.45" rgba="0.24 0.16 0.1 1"/>
    <material name="patient_sclera" shininess="0.8" rgba="0.93 0.92 0.89 1"/>
    <material name="patient_iris" specular="0.6" shininess="0.9" rgba="0.33 0.22 0.12 1"/>
    <material name="patient_pupil" specular="0.7" shininess="0.9" rgba="0.02 0.02 0.02 1"/>
    <material name="patient_mouth" specular="0.05" rgba="0.16 0.05 0.06 1"/>
    <material name="patient_teeth" specular="0.3" shininess="0.6" rgba="0.9 0.88 0.82 1"/>
    <material name="patient_shirt" specular="0.05" shininess="0.1" rgba="0.28 0.36 0.48 1"/>
    <material name="patient_trousers" specular="0.05" shininess="0.1" rgba="0.18 0.19 0.22 1"/>
    <mesh name="patient_face" content_type="model/obj" file="patient/head.obj" inertia="shell"/>
    <mesh name="patient_hair" content_type="model/obj" file="patient/hair.obj" inertia="shell"/>
  </asset>

  <worldbody>
    <geom name="floor" size="4 4 0.05" pos="0.6 0 0" type="plane" contype="0" conaffinity="0" material="room_floor"/>
    <geom name="back_wall" size="2.2 0.03 1.4" pos="0.6 1.73 1.4" type="box" contype="0" conaffinity="0" material="room_wall"/>
    <geom name="front_wall" size="2.2 0.03 1.4" pos="0.6 -2.9 1.4" type="box" contype="0" conaffinity="0" material="room_wall"/>
    <geom name="robot_wall" size="0.03 2.4 1.4" pos="-1.43 -0.5 1.4" type="box" contype="0" conaffinity="0" material="room_wall_accent"/>
    <geom name="patient_wall" size="0.03 2.4 1.4" pos="2.73 -0.5 1.4" type="box" contype="0" conaffinity="0" material="room_wall"/>
    <geom name="ceiling" size="2.2 2.4 0.03" pos="0.6 -0.5 2.8" type="box" contype="0" conaffinity="0" material="room_wall"/>
    <geom name="rug" size="0.95 0.75 0.004" pos="0.55 0 0.004" type="box" contype="0" conaffinity="0" material="room_rug"/>
    <geom name="picture_frame" size="0.42 0.012 0.28" pos="0.55 1.69 1.62" type="box" contype="0" conaffinity="0" material="room_frame"/>
    <geom name="picture" size="0.38 0.012 0.24" pos="0.55 1.675 1.62" type="box" contype="0" conaffinity="0" material="room_art"/>
    <geom name="stand_base" size="0.22 0.02" pos="-0.03 0 0.02" type="cylinder" contype="0" conaffinity="0" material="room_metal"/>
    <geom name="stand_column" size="0.06 0.34" pos="-0.03 0 0.37" type="cylinder" contype="0" conaffinity="0" material="room_metal"/>
    <geom name="stand_top" size="0.12 0.012" pos="-0.03 0 0.7" type="cylinder" contype="0" conaffinity="0" material="room_metal"/>
    <geom name="chair_seat" size="0.24 0.24 0.03" pos="1.22 0 0.42" type="box" contype="0" conaffinity="0" material="room_fabric"/>
    <geom name="chair_back" size="0.03 0.24 0.24" pos="1.48 0 0.72" quat="0.998201 0 -0.059964 0" type="box" contype="0" conaffinity="0" material="room_fabric"/>
    <geom name="chair_leg_0" size="0.018 0.195" pos="1.01 -0.2 0.195" type="cylinder" contype="0" conaffinity="0" material="room_wood"/>
    <geom name="chair_leg_1" size="0.018 0.195" pos="1.01 0.2 0.195" type="cylinder" contype="0" conaffinity="0" material="room_wood"/>
    <geom name="chair_leg_2" size="0.018 0.195" pos="1.43 -0.2 0.195" type="cylinder" contype="0" conaffinity="0" material="room_wood"/>
    <geom name="chair_leg_3" size="0.018 0.195" pos="1.43 0.2 0.195" type="cylinder" contype="0" conaffinity="0" material="room_wood"/>
    <geom name="table_top" size="0.25 0.015" pos="0.55 0.75 0.55" type="cylinder" contype="0" conaffinity="0" material="room_wood"/>
    <geom name="table_column" size="0.03 0.27" pos="0.55 0.75 0.27" type="cylinder" contype="0" conaffinity="0" material="room_wood"/>
    <geom name="table_foot" size="0.16 0.01" pos="0.55 0.75 0.01" type="cylinder" contype="0" conaffinity="0" material="room_wood"/>
    <geom name="cup" size="0.04 0.05" pos="0.5 0.7 0.615" type="cylinder" contype="0" conaffinity="0" material="room_cup"/>
    <geom name="plant_pot" size="0.16 0.2" pos="2.3 1.3 0.2" type="cylinder" contype="0" conaffinity="0" material="room_pot"/>
    <geom name="plant_leaves_0" size="0.26 0.234 0.312" pos="2.3 1.3 0.62" type="ellipsoid" contype="0" conaffinity="0" material="room_leaf"/>
    <geom name="plant_leaves_1" size="0.2 0.18 0.24" pos="2.42 1.2 0.85" type="ellipsoid" contype="0" conaffinity="0" material="room_leaf"/>
    <geom name="plant_leaves_2" size="0.18 0.162 0.216" pos="2.2 1.38 0.95" type="ellipsoid" contype="0" conaffinity="0" material="room_leaf"/>
    <geom name="plant_leaves_3" size="0.14 0.126 0.168" pos="2.32 1.3 1.12" type="ellipsoid" contype="0" conaffinity="0" material="room_leaf"/>
    <camera name="wide" quat="0.734173 0.678962 0 0" pos="0.58 -2.3 1.2" fovy="29"/>
    <camera name="over_patient" quat="0.576545 0.524215 0.421623 0.463712" pos="1.72 -0.36 1.38" fovy="24"/>
    <camera name="over_robot" quat="-0.482794 -0.405974 0.499392 0.593888" pos="-0.55 0.34 1.42" fovy="24"/>
    <light name="key" pos="0.55 -1.6 2.6" dir="0 0.707107 -0.707107" cutoff="50" exponent="1" diffuse="0.62 0.6 0.56" specular="0.18 0.18 0.18"/>
    <light name="fill" castshadow="false" pos="0.55 1.5 1.7" dir="0 -0.928477 -0.371391" cutoff="60" exponent="1" diffuse="0.26 0.27 0.3" specular="0.03 0.03 0.03"/>
    <light name="rim_robot" castshadow="false" pos="-1.1 0.5 2.1" dir="0.730096 -0.331862 -0.597351" cutoff="35" exponent="2" diffuse="0.34 0.35 0.4" specular="0.25 0.25 0.25"/>
    <light name="rim_patient" castshadow="false" pos="2.3 -0.5 2.1" dir="-0.730988 0.317821 -0.60386" cutoff="35" exponent="2" diffuse="0.34 0.33 0.32" specular="0.2 0.2 0.2"/>
    <frame name="robot_mount">
      <body name="base" childclass="ameca" pos="0 0 1">
        <geom name="torso" size="0.11 0.16 0.16" pos="-0.025 0 -0.13" material="body_shell"/>
        <geom name="shoulder_left" size="0.07 0.09 0.05" pos="-0.025 0.135 -0.025" material="body_shell"/>
        <geom name="shoulder_right" size="0.07 0.09 0.05" pos="-0.025 -0.135 -0.025" material="body_shell"/>
        <geom name="trapezius" size="0.075 0.13 0.05" pos="-0.03 0 0" material="body_shell"/>
        <geom name="neck_base" size="0.055 0.07 0.03" pos="-0.015 0 0.03" material="mech"/>
        <geom name="collar" size="0.045 0.012" pos="0 0 0.048" type="cylinder" material="metal"/>
        <body name="neck_lower_pitch_link" pos="0 0 0.04">
          <inertial pos="0 0 0.025" mass="0.65" diaginertia="0.0007 0.0007 0.0004"/>
          <joint name="neck_lower_pitch" class="neck" range="-0.35 0.35" axis="0 1 0"/>
          <joint name="neck_lower_roll" class="neck" range="-0.3 0.3" axis="1 0 0"/>
          <body name="neck_yaw_link">
            <inertial pos="0 0 0.05" mass="0.4" diaginertia="0.0005 0.0005 0.0002"/>
            <joint name="neck_yaw" class="neck" range="-1.2 1.2"/>
            <geom name="neck" size="0.032 0.05" pos="0 0 0.05" quat="0 1 0 0" type="capsule" material="metal"/>
            <geom name="neck_cable_left" size="0.008 0.0475657" pos="-0.002 0.0285 0.0475" quat="0.0262885 -0.599793 -0.799724 0" type="capsule" material="mech"/>
            <geom name="neck_cable_right" size="0.008 0.0475657" pos="-0.002 -0.0285 0.0475" quat="0.0262885 0.599793 -0.799724 0" type="capsule" material="mech"/>
            <geom name="neck_front" size="0.009 0.0400281" pos="0.0315 0 0.04" quat="0.0187401 0 -0.999824 0" type="capsule" material="mech"/>
            <body name="head" pos="0 0 0.11">
              <inertial pos="0.03 0 0.08" mass="2.8" diaginertia="0.013 0.014 0.01"/>
              <joint name="neck_upper_pitch" class="neck" range="-0.45 0.45" axis="0 1 0"/>
              <joint name="neck_upper_roll" class="neck" range="-0.3 0.3" axis="1 0 0"/>
              <geom name="skull" size="0.1 0.081 0.108" pos="-0.005 0 0.1" material="shell"/>
              <geom name="skull_back" size="0.05 0.058 0.045" pos="-0.04 0 0.035" material="mech"/>
              <geom name="ear_left" size="0.017 0.01 0.028" pos="-0.006 0.078 0.085" quat="0.995004 0 -0.0998334 0" material="shell"/>
              <geom name="ear_right" size="0.017 0.01 0.028" pos="-0.006 -0.078 0.085" quat="0.995004 0 -0.0998334 0" material="shell"/>
              <geom name="ear_inner_left" size="0.009 0.004 0.015" pos="-0.004 0.087 0.083" quat="0.995004 0 -0.0998334 0" material="mech"/>
              <geom name="ear_inner_right" size="0.009 0.004 0.015" pos="-0.004 -0.087 0.083" quat="0.995004 0 -0.0998334 0" material="mech"/>
              <geom name="forehead" size="0.076 0.069 0.052" pos="0.032 0 0.125"/>
              <geom name="face_plate" size="0.076 0.072 0.1" pos="0.035 0 0.085"/>
              <geom name="brow_ridge" size="0.063 0.058 0.026" pos="0.047 0 0.118"/>
              <geom name="cheekbone_left" size="0.012 0.02 0.016" pos="0.0874 0.0392 0.08" quat="0.939373 0 0 0.342898"/>
              <geom name="cheekbone_right" size="0.012 0.02 0.016" pos="0.0874 -0.0392 0.08" quat="0.939373 0 0 -0.342898"/>
              <geom name="muzzle" size="0.036 0.04 0.024" pos="0.075 0 0.05"/>
              <geom name="socket_left" size="0.009 0.0175 0.0115" pos="0.099 0.032 0.097" material="socket"/>
              <geom name="socket_right" size="0.009 0.0175 0.0115" pos="0.099 -0.032 0.097" material="socket"/>
              <geom name="mouth_cavity" size="0.027 0.03 0.011" pos="0.075 0 0.031" material="mouth"/>
              <geom name="teeth_upper" size="0.007 0.015 0.0025" pos="0.098 0 0.0335" material="teeth"/>
              <site name="head_frame"/>
              <site name="gaze_origin" pos="0.098 0 0.097"/>
              <camera name="head_forward" quat="-0.5 -0.5 0.5 0.5" pos="0.12 0 0.097" fovy="60"/>
              <body name="eye_left" pos="0.098 0.032 0.097">
                <inertial pos="0 0 0" mass="0.024" diaginertia="1.5e-06 1.5e-06 1.5e-06"/>
                <joint name="eye_left_yaw" class="eye" range="-0.6 0.6"/>
                <joint name="eye_left_pitch" class="eye" range="-0.45 0.45" axis="0 1 0"/>
                <geom name="eye_left_sclera" size="0.0125" type="sphere" material="sclera"/>
                <geom name="eye_left_iris" size="0.0045 0.0068 0.0068" pos="0.0085 0 0" material="iris"/>
                <geom name="eye_left_pupil" size="0.0006 0.0029 0.0029" pos="0.0126 0 0" material="pupil"/>
                <site name="eye_left_gaze"/>
                <camera name="eye_left" quat="-0.5 -0.5 0.5 0.5" pos="0.013 0 0" fovy="70"/>
                <camera name="eye_fovea" quat="-0.5 -0.5 0.5 0.5" pos="0.013 0 0" fovy="20"/>
              </body>
              <body name="eye_right" pos="0.098 -0.032 0.097">
                <inertial pos="0 0 0" mass="0.024" diaginertia="1.5e-06 1.5e-06 1.5e-06"/>
                <joint name="eye_right_yaw" class="eye" range="-0.6 0.6"/>
                <joint name="eye_right_pitch" class="eye" range="-0.45 0.45" axis="0 1 0"/>
                <geom name="eye_right_sclera" size="0.0125" type="sphere" material="sclera"/>
                <geom name="eye_right_iris" size="0.0045 0.0068 0.0068" pos="0.0085 0 0" material="iris"/>
                <geom name="eye_right_pupil" size="0.0006 0.0029 0.0029" pos="0.0126 0 0" material="pupil"/>
                <site name="eye_right_gaze"/>
                <camera name="eye_right" quat="-0.5 -0.5 0.5 0.5" pos="0.013 0 0" fovy="70"/>
                <camera name="eye_gaze" quat="-0.5 -0.5 0.5 0.5" pos="0.013 0 0" fovy="6"/>
              </body>
              <body name="lid_upper_left_link" pos="0.098 0.032 0.097">
                <inertial pos="0.01 0 0.008" mass="0.004" diaginertia="2e-07 2e-07 2e-07"/>
                <joint name="lid_upper_left" class="lid" range="-0.1 0.95"/>
                <geom name="lid_upper_left" size="0.0065 0.019 0.00994" pos="0.00181 0 0.00851" quat="0.777132 0 -0.629337 0" material="lid"/>
              </body>
              <body name="lid_lower_left_link" pos="0.098 0.032 0.097">
                <inertial pos="0.01 0 -0.008" mass="0.003" diaginertia="2e-07 2e-07 2e-07"/>
                <joint name="lid_lower_left" class="lid" range="-0.1 0.5" axis="0 -1 0"/>
                <geom name="lid_lower_left" size="0.0055 0.018 0.00902" pos="0.00272 0 -0.00889" quat="0.803854 0 0.594827 0" material="lid"/>
              </body>
              <body name="lid_upper_right_link" pos="0.098 -0.032 0.097">
                <inertial pos="0.01 0 0.008" mass="0.004" diaginertia="2e-07 2e-07 2e-07"/>
                <joint name="lid_upper_right" class="lid" range="-0.1 0.95"/>
                <geom name="lid_upper_right" size="0.0065 0.019 0.00994" pos="0.00181 0 0.00851" quat="0.777132 0 -0.629337 0" material="lid"/>
              </body>
              <body name="lid_lower_right_link" pos="0.098 -0.032 0.097">
                <inertial pos="0.01 0 -0.008" mass="0.003" diaginertia="2e-07 2e-07 2e-07"/>
                <joint name="lid_lower_right" class="lid" range="-0.1 0.5" axis="0 -1 0"/>
                <geom name="lid_lower_right" size="0.0055 0.018 0.00902" pos="0.00272 0 -0.00889" quat="0.803854 0 0.594827 0" material="lid"/>
              </body>
              <body name="brow_inner_left_link" pos="0.06 0.02 0.121">
                <inertial pos="0.05 0 0" mass="0.005" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="brow_inner_left" class="brow" range="-0.18 0.12"/>
                <geom name="brow_inner_left" size="0.0035 0.0116538" pos="0.0408 0.01 0.001" quat="0.676088 0.634601 0.374415 0" type="capsule" material="brow"/>
              </body>
              <body name="brow_outer_left_link" pos="0.06 0.044 0.121">
                <inertial pos="0.045 0 0" mass="0.005" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="brow_outer_left" class="brow" range="-0.18 0.12"/>
                <geom name="brow_outer_left" size="0.0035 0.0120168" pos="0.02415 0.0055 -0.0005" quat="0.777188 0.40153 0.484513 0" type="capsule" material="brow"/>
              </body>
              <body name="brow_inner_right_link" pos="0.06 -0.02 0.121">
                <inertial pos="0.05 0 0" mass="0.005" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="brow_inner_right" class="brow" range="-0.18 0.12"/>
                <geom name="brow_inner_right" size="0.0035 0.0116538" pos="0.0408 -0.01 0.001" quat="0.676088 -0.634601 0.374415 0" type="capsule" material="brow"/>
              </body>
              <body name="brow_outer_right_link" pos="0.06 -0.044 0.121">
                <inertial pos="0.045 0 0" mass="0.005" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="brow_outer_right" class="brow" range="-0.18 0.12"/>
                <geom name="brow_outer_right" size="0.0035 0.0120168" pos="0.02415 -0.0055 -0.0005" quat="0.777188 -0.40153 0.484513 0" type="capsule" material="brow"/>
              </body>
              <body name="nose_link" pos="0.09 0 0.09">
                <inertial pos="0.025 0 -0.02" mass="0.006" diaginertia="1e-06 1e-06 1e-06"/>
                <joint name="nose_wrinkle" class="nose" range="-0.15 0.05"/>
                <geom name="nose" size="0.014 0.0068 0.022" pos="0.02 0 -0.0133" quat="0.973208 0 -0.229924 0"/>
                <geom name="nose_body" size="0.013 0.0125 0.014" pos="0.021 0 -0.024" quat="0.988771 0 -0.149438 0"/>
                <geom name="nose_tip" size="0.0078 0.009 0.0074" pos="0.0338 0 -0.0282"/>
                <geom name="nose_ala_left" size="0.0085 0.0058 0.0056" pos="0.019 0.0113 -0.031"/>
                <geom name="nose_ala_right" size="0.0085 0.0058 0.0056" pos="0.019 -0.0113 -0.031"/>
                <geom name="nostrils" size="0.006 0.0095 0.0025" pos="0.0305 0 -0.0362" material="socket"/>
              </body>
              <body name="lip_pucker_upper_link" pos="0.07 0 0.06">
                <inertial pos="0.035 0 -0.02" mass="0.01" diaginertia="2e-06 2e-06 2e-06"/>
                <joint name="lip_pucker_upper" class="lip" range="-0.15 0.2" axis="0 1 0"/>
                <body name="lip_upper_left_link" pos="0 0.014 0">
                  <inertial pos="0.036 0 -0.022" mass="0.004" diaginertia="5e-07 5e-07 5e-07"/>
                  <joint name="lip_upper_left" class="lip" range="-0.2 0.15" axis="0 1 0"/>
                  <geom name="lip_upper_left" size="0.0038 0.0125 0.0041" pos="0.0305 0.0035 -0.023" quat="0.985585 0 0 0.169182" material="lip"/>
                </body>
                <body name="lip_upper_center_link">
                  <inertial pos="0.038 0 -0.022" mass="0.004" diaginertia="5e-07 5e-07 5e-07"/>
                  <joint name="lip_upper_center" class="lip" range="-0.2 0.15" axis="0 1 0"/>
                  <geom name="lip_upper_center" size="0.0042 0.0135 0.0045" pos="0.037 0 -0.022" material="lip"/>
                </body>
                <body name="lip_upper_right_link" pos="0 -0.014 0">
                  <inertial pos="0.036 0 -0.022" mass="0.004" diaginertia="5e-07 5e-07 5e-07"/>
                  <joint name="lip_upper_right" class="lip" range="-0.2 0.15" axis="0 1 0"/>
                  <geom name="lip_upper_right" size="0.0038 0.0125 0.0041" pos="0.0305 -0.0035 -0.023" quat="0.985585 0 0 -0.169182" material="lip"/>
                </body>
              </body>
              <body name="lip_corner_left_stretch_link" pos="0.06 0 0.037">
                <inertial pos="0.035 0.03 0" mass="0.004" diaginertia="5e-07 5e-07 5e-07"/>
                <joint name="lip_corner_left_stretch" class="lip" range="-0.12 0.2"/>
                <joint name="lip_corner_left_raise" class="lip" range="-0.3 0.35" axis="1 0 0"/>
                <geom name="lip_corner_left" size="0.0042 0.00649519" pos="0.03775 0.02325 0.00025" quat="0.720587 0.667686 0.186952 0" type="capsule" material="lip"/>
              </body>
              <body name="lip_corner_right_stretch_link" pos="0.06 0 0.037">
                <inertial pos="0.035 -0.03 0" mass="0.004" diaginertia="5e-07 5e-07 5e-07"/>
                <joint name="lip_corner_right_stretch" class="lip" range="-0.12 0.2" axis="0 0 -1"/>
                <joint name="lip_corner_right_raise" class="lip" range="-0.3 0.35" axis="-1 0 0"/>
                <geom name="lip_corner_right" size="0.0042 0.00649519" pos="0.03775 -0.02325 0.00025" quat="0.720587 -0.667686 0.186952 0" type="capsule" material="lip"/>
              </body>
              <body name="jaw" pos="0.035 0 0.06">
                <inertial pos="0.045 0 -0.04" mass="0.09" diaginertia="8e-05 8e-05 8e-05"/>
                <joint name="jaw_pitch" class="jaw" range="-0.05 0.35" axis="0 1 0"/>
                <joint name="jaw_yaw" class="jaw" range="-0.08 0.08"/>
                <geom name="chin" size="0.0118 0.02 0.014" pos="0.057 0 -0.056"/>
                <geom name="mandible" size="0.062 0.039 0.04" pos="0.01 0 -0.042"/>
                <geom name="jaw_inner" size="0.014 0.02 0.005" pos="0.053 0 -0.032" material="mouth"/>
                <body name="lip_pucker_lower_link" pos="0.035 0 -0.02">
                  <inertial pos="0.035 0 -0.005" mass="0.01" diaginertia="2e-06 2e-06 2e-06"/>
                  <joint name="lip_pucker_lower" class="lip" range="-0.15 0.2" axis="0 -1 0"/>
                  <body name="lip_lower_left_link" pos="0 0.014 0">
                    <inertial pos="0.034 0 -0.008" mass="0.004" diaginertia="5e-07 5e-07 5e-07"/>
                    <joint name="lip_lower_left" class="lip" range="-0.2 0.15" axis="0 -1 0"/>
                    <geom name="lip_lower_left" size="0.004 0.0128 0.0048" pos="0.0295 0.0035 -0.0065" quat="0.989506 0 0 0.144492" material="lip"/>
                  </body>
                  <body name="lip_lower_center_link">
                    <inertial pos="0.036 0 -0.008" mass="0.004" diaginertia="5e-07 5e-07 5e-07"/>
                    <joint name="lip_lower_center" class="lip" range="-0.2 0.15" axis="0 -1 0"/>
                    <geom name="lip_lower_center" size="0.0045 0.014 0.005" pos="0.036 0 -0.008" material="lip"/>
                  </body>
                  <body name="lip_lower_right_link" pos="0 -0.014 0">
                    <inertial pos="0.034 0 -0.008" mass="0.004" diaginertia="5e-07 5e-07 5e-07"/>
                    <joint name="lip_lower_right" class="lip" range="-0.2 0.15" axis="0 -1 0"/>
                    <geom name="lip_lower_right" size="0.004 0.0128 0.0048" pos="0.0295 -0.0035 -0.0065" quat="0.989506 0 0 -0.144492" material="lip"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </frame>
    <frame name="patient_seat" pos="1.1 0 0">
      <body name="patient" childclass="patient">
        <geom name="patient_seat_pelvis" size="0.12 0.17 0.09" pos="0.07 0 0.42" type="ellipsoid" material="patient_trousers"/>
        <geom name="patient_thigh_left" size="0.075 0.200141" pos="-0.15 -0.1025 0.4" quat="0.707107 -0.0264979 0.70661 0" type="capsule" material="patient_trousers"/>
        <geom name="patient_thigh_right" size="0.075 0.200141" pos="-0.15 0.1025 0.4" quat="0.707107 0.0264979 0.70661 0" type="capsule" material="patient_trousers"/>
        <camera name="patient_front" quat="-0.5 -0.5 0.5 0.5" pos="-0.45 0 1.15" fovy="30"/>
        <camera name="patient_three_quarter" quat="-0.331588 -0.300083 0.600166 0.663175" pos="-0.4 0.3 1.2" fovy="32"/>
        <body name="patient_torso" pos="0.05 0 0.42" gravcomp="1">
          <inertial pos="0 0 0.3" mass="30" diaginertia="1.2 1 0.5"/>
          <joint name="patient_torso_pitch" range="-0.15 0.45" axis="0 -1 0"/>
          <geom name="patient_abdomen" size="0.115 0.155 0.18" pos="0.005 0 0.17" type="ellipsoid" material="patient_shirt"/>
          <geom name="patient_chest" size="0.11 0.17 0.2" pos="0 0 0.38" type="ellipsoid" material="patient_shirt"/>
          <geom name="patient_shoulders" size="0.055 0.165" pos="0.012 0 0.515" quat="0.707107 0.707107 0 0" type="capsule" material="patient_shirt"/>
          <geom name="patient_trapezius_left" size="0.045 0.0566238" pos="0.025 -0.085 0.5315" quat="0.775595 -0.62618 0.0796956 0" type="capsule" material="patient_shirt"/>
          <geom name="patient_trapezius_right" size="0.045 0.0566238" pos="0.025 0.085 0.5315" quat="0.775595 0.62618 0.0796956 0" type="capsule" material="patient_shirt"/>
          <geom name="patient_upper_arm_left" size="0.05 0.05 0.182755" pos="0.015 -0.2085 0.3675" quat="0.999651 -0.00957899 0.0246317 0" type="ellipsoid" material="patient_shirt"/>
          <geom name="patient_upper_arm_right" size="0.05 0.05 0.182755" pos="0.015 0.2085 0.3675" quat="0.999651 0.00957899 0.0246317 0" type="ellipsoid" material="patient_shirt"/>
          <geom name="patient_forearm_left" size="0.029 0.140245" pos="-0.1125 -0.1725 0.1475" quat="0.85019 0.115318 0.51369 0" type="capsule" material="patient_shirt"/>
          <geom name="patient_forearm_right" size="0.029 0.140245" pos="-0.1125 0.1725 0.1475" quat="0.85019 -0.115318 0.51369 0" type="capsule" material="patient_shirt"/>
          <geom name="patient_forearm_muscle_left" size="0.041 0.041 0.12084" pos="-0.065 -0.1835 0.175" quat="0.85298 0.113996 0.509344 0" type="ellipsoid" material="patient_shirt"/>
          <geom name="patient_forearm_muscle_right" size="0.041 0.041 0.12084" pos="-0.065 0.1835 0.175" quat="0.85298 -0.113996 0.509344 0" type="ellipsoid" material="patient_shirt"/>
          <geom name="patient_hand_left" size="0.046 0.036 0.015" pos="-0.272 -0.132 0.074" quat="0.997189 0 -0.0749297 0" type="ellipsoid" material="patient_skin_plain"/>
          <geom name="patient_hand_right" size="0.046 0.036 0.015" pos="-0.272 0.132 0.074" quat="0.997189 0 -0.0749297 0" type="ellipsoid" material="patient_skin_plain"/>
          <geom name="patient_fingers_left" size="0.034 0.035 0.011" pos="-0.322 -0.128 0.056" quat="0.955336 0 -0.29552 0" type="ellipsoid" material="patient_skin_plain"/>
          <geom name="patient_fingers_right" size="0.034 0.035 0.011" pos="-0.322 0.128 0.056" quat="0.955336 0 -0.29552 0" type="ellipsoid" material="patient_skin_plain"/>
          <geom name="patient_thumb_left" size="0.0105 0.02502" pos="-0.274 -0.095 0.075" quat="0.774545 0.129005 0.619223 0" type="capsule" material="patient_skin_plain"/>
          <geom name="patient_thumb_right" size="0.0105 0.02502" pos="-0.274 0.095 0.075" quat="0.774545 -0.129005 0.619223 0" type="capsule" material="patient_skin_plain"/>
          <geom name="patient_collar" size="0.05 0.01" pos="0.008 0 0.58" type="cylinder" material="patient_shirt"/>
          <body name="patient_neck" pos="0.005 0 0.58" gravcomp="1">
            <inertial pos="0 0 0.04" mass="1" diaginertia="0.002 0.002 0.001"/>
            <geom name="patient_neck" size="0.039 0.0575087" pos="0.001 0 0.0275" quat="0.00869467 0 0.999962 0" type="capsule" material="patient_skin_plain"/>
            <body name="patient_head" pos="-0.01 0 0.085" gravcomp="1">
              <inertial pos="0.005 0 0.105" mass="4.5" diaginertia="0.025 0.027 0.02"/>
              <joint name="patient_neck_yaw" range="-1.2 1.2"/>
              <joint name="patient_neck_pitch" range="-0.6 0.5" axis="0 1 0"/>
              <joint name="patient_neck_roll" range="-0.5 0.5" axis="1 0 0"/>
              <geom name="patient_face" pos="-0.045 0 0.085" quat="1 0 0 0" type="mesh" material="patient_skin" mesh="patient_face"/>
              <geom name="patient_hair" pos="-0.045 0 0.085" quat="1 0 0 0" type="mesh" material="patient_hair" mesh="patient_hair"/>
              <geom name="patient_mouth_cavity" size="0.021 0.027 0.019" pos="-0.053 0 0.011" type="ellipsoid" material="patient_mouth"/>
              <geom name="patient_teeth_upper" size="0.0045 0.0175 0.0035" pos="-0.0705 0 0.0128" type="ellipsoid" material="patient_teeth"/>
              <site name="patient_eye_mid" size="0.003" pos="-0.045 0 0.085" group="4"/>
              <body name="patient_eye_left" pos="-0.045 -0.0315 0.085" gravcomp="1">
                <inertial pos="0 0 0" mass="0.0075" diaginertia="4.3e-07 4.3e-07 4.3e-07"/>
                <joint name="patient_eye_left_yaw" class="patient_eye" range="-0.6 0.6"/>
                <joint name="patient_eye_left_pitch" class="patient_eye" range="-0.45 0.45" axis="0 1 0"/>
                <geom name="patient_eye_left_sclera" size="0.012" material="patient_sclera"/>
                <geom name="patient_eye_left_iris" size="0.0014 0.0055 0.0055" pos="-0.01105 0 0" type="ellipsoid" material="patient_iris"/>
                <geom name="patient_eye_left_pupil" size="0.0006 0.0023 0.0023" pos="-0.01215 0 0" type="ellipsoid" material="patient_pupil"/>
              </body>
              <body name="patient_eye_right" pos="-0.045 0.0315 0.085" gravcomp="1">
                <inertial pos="0 0 0" mass="0.0075" diaginertia="4.3e-07 4.3e-07 4.3e-07"/>
                <joint name="patient_eye_right_yaw" class="patient_eye" range="-0.6 0.6"/>
                <joint name="patient_eye_right_pitch" class="patient_eye" range="-0.45 0.45" axis="0 1 0"/>
                <geom name="patient_eye_right_sclera" size="0.012" material="patient_sclera"/>
                <geom name="patient_eye_right_iris" size="0.0014 0.0055 0.0055" pos="-0.01105 0 0" type="ellipsoid" material="patient_iris"/>
                <geom name="patient_eye_right_pupil" size="0.0006 0.0023 0.0023" pos="-0.01215 0 0" type="ellipsoid" material="patient_pupil"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </frame>
  </worldbody>

  <actuator>
    <general name="neck_lower_pitch_act" class="neck" joint="neck_lower_pitch"/>
    <general name="neck_lower_roll_act" class="neck" joint="neck_lower_roll"/>
    <general name="neck_yaw_act" class="neck" joint="neck_yaw"/>
    <general name="neck_upper_pitch_act" class="neck" joint="neck_upper_pitch"/>
    <general name="neck_upper_roll_act" class="neck" joint="neck_upper_roll"/>
    <general name="eye_left_yaw_act" class="eye" joint="eye_left_yaw"/>
    <general name="eye_left_pitch_act" class="eye" joint="eye_left_pitch"/>
    <general name="eye_right_yaw_act" class="eye" joint="eye_right_yaw"/>
    <general name="eye_right_pitch_act" class="eye" joint="eye_right_pitch"/>
    <general name="lid_upper_left_act" class="lid" joint="lid_upper_left"/>
    <general name="lid_lower_left_act" class="lid" joint="lid_lower_left"/>
    <general name="lid_upper_right_act" class="lid" joint="lid_upper_right"/>
    <general name="lid_lower_right_act" class="lid" joint="lid_lower_right"/>
    <general name="brow_inner_left_act" class="brow" joint="brow_inner_left"/>
    <general name="brow_outer_left_act" class="brow" joint="brow_outer_left"/>
    <general name="brow_inner_right_act" class="brow" joint="brow_inner_right"/>
    <general name="brow_outer_right_act" class="brow" joint="brow_outer_right"/>
    <general name="nose_wrinkle_act" class="nose" joint="nose_wrinkle"/>
    <general name="lip_pucker_upper_act" class="lip" joint="lip_pucker_upper"/>
    <general name="lip_upper_left_act" class="lip" joint="lip_upper_left"/>
    <general name="lip_upper_center_act" class="lip" joint="lip_upper_center"/>
    <general name="lip_upper_right_act" class="lip" joint="lip_upper_right"/>
    <general name="lip_corner_left_stretch_act" class="lip" joint="lip_corner_left_stretch"/>
    <general name="lip_corner_left_raise_act" class="lip" joint="lip_corner_left_raise"/>
    <general name="lip_corner_right_stretch_act" class="lip" joint="lip_corner_right_stretch"/>
    <general name="lip_corner_right_raise_act" class="lip" joint="lip_corner_right_raise"/>
    <general name="jaw_pitch_act" class="jaw" joint="jaw_pitch"/>
    <general name="jaw_yaw_act" class="jaw" joint="jaw_yaw"/>
    <general name="lip_pucker_lower_act" class="lip" joint="lip_pucker_lower"/>
    <general name="lip_lower_left_act" class="lip" joint="lip_lower_left"/>
    <general name="lip_lower_center_act" class="lip" joint="lip_lower_center"/>
    <general name="lip_lower_right_act" class="lip" joint="lip_lower_right"/>
  </actuator>
</mujoco>
