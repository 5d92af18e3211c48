<mujoco model="ameca_head">
  <!--
    Ameca (Engineered Arts, 2nd generation) head and neck: 5 neck motors and 27 face motors
    (4 eyeball, 4 eyelid, 4 eyebrow, 2 jaw, 12 lip, 1 nose), every one a hinge joint driven by a
    position servo named <joint>_act. Engineered Arts publishes no ranges, gains or masses:
    every value here is an assumption, listed with its reasoning in README.md. Values MuJoCo has
    no place for (velocity / acceleration / jerk limits, torque ratings, thermal constants, gear
    ratios) live beside this file in actuators.json.

    Frames: x forward (out of the face), y to the robot's left, z up. A positive pitch (about +y)
    tilts the face down; a positive yaw (about +z) turns it to the robot's left.
  -->
  <compiler angle="radian" autolimits="true"/>

  <!-- RK4 at 1/700 s (7 steps per 10 ms control tick): the largest step at which the shipped
       scripts and a random stream stay within 1e-3 rad of converged physics and every wear
       figure within 2 % (README.md, "The physics step"). The face servos' 2-3 ms time
       constants make first-order integrators (implicitfast) err by several times on their
       torques at any step above a few microseconds. -->
  <option timestep="0.0014285714285714286" integrator="RK4"/>

  <asset>
    <!-- Ameca look: light, slightly bluish grey rubber face skin over a darker grey shell and
         exposed dark mechanics on the sides, back and neck. Speculars stay low (matte rubber). -->
    <material name="skin" rgba="0.70 0.73 0.78 1" specular="0.18" shininess="0.3"/>
    <material name="skin_dark" rgba="0.50 0.52 0.56 1" specular="0.15" shininess="0.3"/>
    <material name="shell" rgba="0.36 0.38 0.41 1" specular="0.3" shininess="0.5"/>
    <material name="body_shell" rgba="0.50 0.52 0.55 1" specular="0.3" shininess="0.5"/>
    <material name="mech" rgba="0.16 0.17 0.19 1" specular="0.35" shininess="0.6"/>
    <material name="metal" rgba="0.30 0.31 0.33 1" specular="0.5" shininess="0.7"/>
    <material name="socket" rgba="0.10 0.10 0.11 1" specular="0.1"/>
    <material name="sclera" rgba="0.86 0.86 0.84 1" specular="0.4" shininess="0.8"/>
    <material name="iris" rgba="0.30 0.50 0.66 1" specular="0.5" shininess="0.9"/>
    <material name="pupil" rgba="0.02 0.02 0.03 1" specular="0.6" shininess="0.9"/>
    <material name="lid" rgba="0.66 0.69 0.73 1" specular="0.2" shininess="0.3"/>
    <material name="brow" rgba="0.26 0.27 0.30 1" specular="0.1"/>
    <material name="lip" rgba="0.55 0.55 0.60 1" specular="0.12" shininess="0.35"/>
    <material name="mouth" rgba="0.09 0.06 0.06 1" specular="0.05"/>
    <material name="teeth" rgba="0.80 0.80 0.78 1" specular="0.3" shininess="0.6"/>
  </asset>

  <default>
    <default class="ameca">
      <!-- End stops: stiffer than MuJoCo's default (0.02 s time constant), as a mechanical stop is;
           MuJoCo raises the time constant to two steps where the step needs it. -->
      <joint type="hinge" limited="true" solreflimit="0.004 1"/>
      <geom type="ellipsoid" contype="0" conaffinity="0" group="2" density="0" material="skin"/>
      <site group="4" size="0.002"/>
      <!-- One class per actuator family: reflected rotor inertia as armature, gear-train
           friction, servo gains and the peak torque the servo can give. -->
      <default class="neck">
        <joint armature="0.08" damping="0.5"/>
        <position kp="150" kv="6" forcerange="-12 12"/>
      </default>
      <default class="eye">
        <joint armature="2e-4" damping="0.002"/>
        <position kp="3" kv="0.05" forcerange="-0.6 0.6"/>
      </default>
      <default class="lid">
        <joint axis="0 1 0" armature="5e-5" damping="5e-4"/>
        <position kp="1.5" kv="0.02" forcerange="-0.3 0.3"/>
      </default>
      <default class="brow">
        <joint axis="0 1 0" armature="1e-4" damping="0.002"/>
        <position kp="1" kv="0.02" forcerange="-0.3 0.3"/>
      </default>
      <default class="jaw">
        <joint armature="1e-3" damping="0.01"/>
        <position kp="8" kv="0.2" forcerange="-2 2"/>
      </default>
      <default class="lip">
        <joint armature="1e-4" damping="0.002"/>
        <position kp="1" kv="0.02" forcerange="-0.3 0.3"/>
      </default>
      <default class="nose">
        <joint axis="0 1 0" armature="1e-4" damping="0.002"/>
        <position kp="1" kv="0.02" forcerange="-0.3 0.3"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 1.0" childclass="ameca">
      <!-- Fixed torso and shoulder shell the neck stands on. -->
      <geom name="torso" size="0.11 0.16 0.16" pos="-0.025 0 -0.13" material="body_shell"/>
      <geom name="shoulder_left" size="0.07 0.09 0.05" pos="-0.025 0.135 -0.025"
            material="body_shell"/>
      <geom name="shoulder_right" size="0.07 0.09 0.05" pos="-0.025 -0.135 -0.025"
            material="body_shell"/>
      <geom name="trapezius" size="0.075 0.13 0.05" pos="-0.03 0 0.0" material="body_shell"/>
      <geom name="neck_base" size="0.055 0.07 0.03" pos="-0.015 0 0.03" material="mech"/>
      <geom name="collar" type="cylinder" size="0.045 0.012" pos="0 0 0.048" material="metal"/>
      <body name="neck_lower_pitch_link" pos="0 0 0.04">
        <inertial pos="0 0 0.025" mass="0.65" diaginertia="7e-4 7e-4 4e-4"/>
        <joint name="neck_lower_pitch" class="neck" axis="0 1 0" range="-0.35 0.35"/>
        <joint name="neck_lower_roll" class="neck" axis="1 0 0" range="-0.3 0.3"/>
        <body name="neck_yaw_link">
          <inertial pos="0 0 0.05" mass="0.4" diaginertia="5e-4 5e-4 2e-4"/>
          <joint name="neck_yaw" class="neck" axis="0 0 1" range="-1.2 1.2"/>
          <geom name="neck" type="capsule" size="0.032" fromto="0 0 0 0 0 0.1" material="metal"/>
          <geom name="neck_cable_left" type="capsule" size="0.008"
                fromto="-0.004 0.03 0.0 0.0 0.027 0.095" material="mech"/>
          <geom name="neck_cable_right" type="capsule" size="0.008"
                fromto="-0.004 -0.03 0.0 0.0 -0.027 0.095" material="mech"/>
          <geom name="neck_front" type="capsule" size="0.009"
                fromto="0.03 0 0.0 0.033 0 0.08" material="mech"/>
          <body name="head" pos="0 0 0.11">
            <inertial pos="0.03 0 0.08" mass="2.8" diaginertia="0.013 0.014 0.010"/>
            <joint name="neck_upper_pitch" class="neck" axis="0 1 0" range="-0.45 0.45"/>
            <joint name="neck_upper_roll" class="neck" axis="1 0 0" range="-0.3 0.3"/>
            <site name="head_frame" pos="0 0 0"/>
            <!-- Shell: darker grey cranium and exposed mechanics at the sides and back. -->
            <geom name="skull" size="0.1 0.081 0.108" pos="-0.005 0 0.1" material="shell"/>
            <geom name="skull_back" size="0.05 0.058 0.045" pos="-0.04 0 0.035" material="mech"/>
            <geom name="ear_left" size="0.017 0.01 0.028" pos="-0.006 0.078 0.085"
                  euler="0 -0.2 0" material="shell"/>
            <geom name="ear_right" size="0.017 0.01 0.028" pos="-0.006 -0.078 0.085"
                  euler="0 -0.2 0" material="shell"/>
            <geom name="ear_inner_left" size="0.009 0.004 0.015" pos="-0.004 0.087 0.083"
                  euler="0 -0.2 0" material="mech"/>
            <geom name="ear_inner_right" size="0.009 0.004 0.015" pos="-0.004 -0.087 0.083"
                  euler="0 -0.2 0" material="mech"/>
            <!-- Face skin: an egg-shaped mask plus forehead, with low relief for the brow ridge,
                 cheekbones and upper lip; the jaw carries the chin and lower face. The mouth
                 cavity sits behind the closed lips and shows only when the jaw opens. -->
            <geom name="forehead" size="0.076 0.069 0.052" pos="0.032 0 0.125"/>
            <geom name="face_plate" size="0.076 0.072 0.1" pos="0.035 0 0.085"/>
            <geom name="brow_ridge" size="0.063 0.058 0.026" pos="0.047 0 0.118"/>
            <geom name="cheekbone_left" size="0.012 0.02 0.016"
                  pos="0.0874 0.0392 0.08" euler="0 0 0.7"/>
            <geom name="cheekbone_right" size="0.012 0.02 0.016"
                  pos="0.0874 -0.0392 0.08" euler="0 0 -0.7"/>
            <geom name="muzzle" size="0.036 0.04 0.024" pos="0.075 0 0.05"/>
            <geom name="socket_left" size="0.009 0.0175 0.0115" pos="0.099 0.032 0.097"
                  material="socket"/>
            <geom name="socket_right" size="0.009 0.0175 0.0115" pos="0.099 -0.032 0.097"
                  material="socket"/>
            <geom name="mouth_cavity" size="0.027 0.03 0.011" pos="0.075 0 0.031"
                  material="mouth"/>
            <geom name="teeth_upper" size="0.007 0.015 0.0025" pos="0.098 0 0.0335"
                  material="teeth"/>
            <site name="gaze_origin" pos="0.098 0 0.097"/>
            <camera name="head_forward" pos="0.12 0 0.097" xyaxes="0 -1 0 0 0 1" fovy="60"/>

            <!-- Eyes: yaw then pitch, about the eyeball centre. Camera sites look along +x. -->
            <body name="eye_left" pos="0.098 0.032 0.097">
              <inertial pos="0 0 0" mass="0.024" diaginertia="1.5e-6 1.5e-6 1.5e-6"/>
              <joint name="eye_left_yaw" class="eye" axis="0 0 1" range="-0.6 0.6"/>
              <joint name="eye_left_pitch" class="eye" axis="0 1 0" range="-0.45 0.45"/>
              <geom name="eye_left_sclera" type="sphere" size="0.0125" material="sclera"/>
              <geom name="eye_left_iris" size="0.0045 0.0068 0.0068" pos="0.0085 0 0"
                    material="iris"/>
              <geom name="eye_left_pupil" size="0.0006 0.0029 0.0029" pos="0.0126 0 0"
                    material="pupil"/>
              <site name="eye_left_gaze" pos="0 0 0"/>
              <camera name="eye_left" pos="0.013 0 0" xyaxes="0 -1 0 0 0 1" fovy="70"/>
              <!-- The robot's perception camera: a narrow view along the left eye's gaze (the
                   face fills about half of it at the interview distance), so where the robot
                   looks decides what it sees. twin.perception renders it. -->
              <camera name="eye_fovea" pos="0.013 0 0" xyaxes="0 -1 0 0 0 1" fovy="20"/>
            </body>
            <body name="eye_right" pos="0.098 -0.032 0.097">
              <inertial pos="0 0 0" mass="0.024" diaginertia="1.5e-6 1.5e-6 1.5e-6"/>
              <joint name="eye_right_yaw" class="eye" axis="0 0 1" range="-0.6 0.6"/>
              <joint name="eye_right_pitch" class="eye" axis="0 1 0" range="-0.45 0.45"/>
              <geom name="eye_right_sclera" type="sphere" size="0.0125" material="sclera"/>
              <geom name="eye_right_iris" size="0.0045 0.0068 0.0068" pos="0.0085 0 0"
                    material="iris"/>
              <geom name="eye_right_pupil" size="0.0006 0.0029 0.0029" pos="0.0126 0 0"
                    material="pupil"/>
              <site name="eye_right_gaze" pos="0 0 0"/>
              <camera name="eye_right" pos="0.013 0 0" xyaxes="0 -1 0 0 0 1" fovy="70"/>
              <!-- The gaze fovea: a 6° view along the right eye, which fixates the patient's eyes
                   (1.1 mm a pixel at 96 px and 1 m: the iris moves about 4 px over its range).
                   twin.perception reads eye-in-head gaze from it. -->
              <camera name="eye_gaze" pos="0.013 0 0" xyaxes="0 -1 0 0 0 1" fovy="6"/>
            </body>

            <!-- Eyelids pivot on the eyeball centre; a positive angle closes the lid. At 0 the
                 upper lid rests above the iris and the lower lid below it. Each lid is a thick
                 shell whose outer face follows the eyeball, so the closed lids meet over it. -->
            <body name="lid_upper_left_link" pos="0.098 0.032 0.097">
              <inertial pos="0.01 0 0.008" mass="0.004" diaginertia="2e-7 2e-7 2e-7"/>
              <joint name="lid_upper_left" class="lid" range="-0.1 0.95"/>
              <geom name="lid_upper_left" size="0.0065 0.019 0.00994" pos="0.00181 0 0.00851"
                    euler="0 -1.3614 0" material="lid"/>
            </body>
            <body name="lid_lower_left_link" pos="0.098 0.032 0.097">
              <inertial pos="0.01 0 -0.008" mass="0.003" diaginertia="2e-7 2e-7 2e-7"/>
              <joint name="lid_lower_left" class="lid" axis="0 -1 0" range="-0.1 0.5"/>
              <geom name="lid_lower_left" size="0.0055 0.018 0.00902" pos="0.00272 0 -0.00889"
                    euler="0 1.2741 0" material="lid"/>
            </body>
            <body name="lid_upper_right_link" pos="0.098 -0.032 0.097">
              <inertial pos="0.01 0 0.008" mass="0.004" diaginertia="2e-7 2e-7 2e-7"/>
              <joint name="lid_upper_right" class="lid" range="-0.1 0.95"/>
              <geom name="lid_upper_right" size="0.0065 0.019 0.00994" pos="0.00181 0 0.00851"
                    euler="0 -1.3614 0" material="lid"/>
            </body>
            <body name="lid_lower_right_link" pos="0.098 -0.032 0.097">
              <inertial pos="0.01 0 -0.008" mass="0.003" diaginertia="2e-7 2e-7 2e-7"/>
              <joint name="lid_lower_right" class="lid" axis="0 -1 0" range="-0.1 0.5"/>
              <geom name="lid_lower_right" size="0.0055 0.018 0.00902" pos="0.00272 0 -0.00889"
                    euler="0 1.2741 0" material="lid"/>
            </body>

            <!-- Brows: each half is a lever pivoting 5 cm behind it; a negative angle raises it. -->
            <body name="brow_inner_left_link" pos="0.06 0.02 0.121">
              <inertial pos="0.05 0 0" mass="0.005" diaginertia="1e-6 1e-6 1e-6"/>
              <joint name="brow_inner_left" class="brow" range="-0.18 0.12"/>
              <geom name="brow_inner_left" type="capsule" size="0.0035"
                    fromto="0.0467 0 0 0.0349 0.02 0.002" material="brow"/>
            </body>
            <body name="brow_outer_left_link" pos="0.06 0.044 0.121">
              <inertial pos="0.045 0 0" mass="0.005" diaginertia="1e-6 1e-6 1e-6"/>
              <joint name="brow_outer_left" class="brow" range="-0.18 0.12"/>
              <geom name="brow_outer_left" type="capsule" size="0.0035"
                    fromto="0.0332 -0.002 0.002 0.0151 0.013 -0.003" material="brow"/>
            </body>
            <body name="brow_inner_right_link" pos="0.06 -0.02 0.121">
              <inertial pos="0.05 0 0" mass="0.005" diaginertia="1e-6 1e-6 1e-6"/>
              <joint name="brow_inner_right" class="brow" range="-0.18 0.12"/>
              <geom name="brow_inner_right" type="capsule" size="0.0035"
                    fromto="0.0467 0 0 0.0349 -0.02 0.002" material="brow"/>
            </body>
            <body name="brow_outer_right_link" pos="0.06 -0.044 0.121">
              <inertial pos="0.045 0 0" mass="0.005" diaginertia="1e-6 1e-6 1e-6"/>
              <joint name="brow_outer_right" class="brow" range="-0.18 0.12"/>
              <geom name="brow_outer_right" type="capsule" size="0.0035"
                    fromto="0.0332 0.002 0.002 0.0151 -0.013 -0.003" material="brow"/>
            </body>

            <!-- Nose: a lever from the bridge; a negative angle wrinkles (lifts) the tip. -->
            <body name="nose_link" pos="0.09 0 0.09">
              <inertial pos="0.025 0 -0.02" mass="0.006" diaginertia="1e-6 1e-6 1e-6"/>
              <joint name="nose_wrinkle" class="nose" range="-0.15 0.05"/>
              <geom name="nose" size="0.014 0.0068 0.022" pos="0.02 0 -0.0133" euler="0 -0.464 0"/>
              <geom name="nose_body" size="0.013 0.0125 0.014"
                    pos="0.021 0 -0.024" euler="0 -0.3 0"/>
              <geom name="nose_tip" size="0.0078 0.009 0.0074" pos="0.0338 0 -0.0282"/>
              <geom name="nose_ala_left" size="0.0085 0.0058 0.0056" pos="0.019 0.0113 -0.031"/>
              <geom name="nose_ala_right" size="0.0085 0.0058 0.0056" pos="0.019 -0.0113 -0.031"/>
              <geom name="nostrils" size="0.006 0.0095 0.0025" pos="0.0305 0 -0.0362"
                    material="socket"/>
            </body>

            <!-- Upper lip: a pucker lever carrying three segments that raise or lower. -->
            <body name="lip_pucker_upper_link" pos="0.07 0 0.06">
              <inertial pos="0.035 0 -0.02" mass="0.01" diaginertia="2e-6 2e-6 2e-6"/>
              <joint name="lip_pucker_upper" class="lip" axis="0 1 0" range="-0.15 0.2"/>
              <body name="lip_upper_left_link" pos="0 0.014 0">
                <inertial pos="0.036 0 -0.022" mass="0.004" diaginertia="5e-7 5e-7 5e-7"/>
                <joint name="lip_upper_left" class="lip" axis="0 1 0" range="-0.2 0.15"/>
                <geom name="lip_upper_left" size="0.0038 0.0125 0.0041"
                      pos="0.0305 0.0035 -0.023" euler="0 0 0.34" material="lip"/>
              </body>
              <body name="lip_upper_center_link">
                <inertial pos="0.038 0 -0.022" mass="0.004" diaginertia="5e-7 5e-7 5e-7"/>
                <joint name="lip_upper_center" class="lip" axis="0 1 0" range="-0.2 0.15"/>
                <geom name="lip_upper_center" size="0.0042 0.0135 0.0045"
                      pos="0.037 0 -0.022" material="lip"/>
              </body>
              <body name="lip_upper_right_link" pos="0 -0.014 0">
                <inertial pos="0.036 0 -0.022" mass="0.004" diaginertia="5e-7 5e-7 5e-7"/>
                <joint name="lip_upper_right" class="lip" axis="0 1 0" range="-0.2 0.15"/>
                <geom name="lip_upper_right" size="0.0038 0.0125 0.0041"
                      pos="0.0305 -0.0035 -0.023" euler="0 0 -0.34" material="lip"/>
              </body>
            </body>

            <!-- Mouth corners: stretch (lateral swing about z) then raise (about x). -->
            <body name="lip_corner_left_stretch_link" pos="0.06 0.0 0.037">
              <inertial pos="0.035 0.03 0" mass="0.004" diaginertia="5e-7 5e-7 5e-7"/>
              <joint name="lip_corner_left_stretch" class="lip" axis="0 0 1" range="-0.12 0.2"/>
              <joint name="lip_corner_left_raise" class="lip" axis="1 0 0" range="-0.3 0.35"/>
              <geom name="lip_corner_left" type="capsule" size="0.0042"
                    fromto="0.0395 0.017 0.0005 0.036 0.0295 0" material="lip"/>
            </body>
            <body name="lip_corner_right_stretch_link" pos="0.06 0.0 0.037">
              <inertial pos="0.035 -0.03 0" mass="0.004" diaginertia="5e-7 5e-7 5e-7"/>
              <joint name="lip_corner_right_stretch" class="lip" axis="0 0 -1" range="-0.12 0.2"/>
              <joint name="lip_corner_right_raise" class="lip" axis="-1 0 0" range="-0.3 0.35"/>
              <geom name="lip_corner_right" type="capsule" size="0.0042"
                    fromto="0.0395 -0.017 0.0005 0.036 -0.0295 0" material="lip"/>
            </body>

            <!-- Jaw: opens about the temporomandibular axis and slides sideways (yaw); it
                 carries the lower lip's pucker lever and its three segments. -->
            <body name="jaw" pos="0.035 0 0.06">
              <inertial pos="0.045 0 -0.04" mass="0.09" diaginertia="8e-5 8e-5 8e-5"/>
              <joint name="jaw_pitch" class="jaw" axis="0 1 0" range="-0.05 0.35"/>
              <joint name="jaw_yaw" class="jaw" axis="0 0 1" range="-0.08 0.08"/>
              <geom name="chin" size="0.0118 0.02 0.014" pos="0.057 0 -0.056"/>
              <geom name="mandible" size="0.062 0.039 0.04" pos="0.01 0 -0.042"/>
              <geom name="jaw_inner" size="0.014 0.02 0.005" pos="0.053 0 -0.032"
                    material="mouth"/>
              <body name="lip_pucker_lower_link" pos="0.035 0 -0.02">
                <inertial pos="0.035 0 -0.005" mass="0.01" diaginertia="2e-6 2e-6 2e-6"/>
                <joint name="lip_pucker_lower" class="lip" axis="0 -1 0" range="-0.15 0.2"/>
                <body name="lip_lower_left_link" pos="0 0.014 0">
                  <inertial pos="0.034 0 -0.008" mass="0.004" diaginertia="5e-7 5e-7 5e-7"/>
                  <joint name="lip_lower_left" class="lip" axis="0 -1 0" range="-0.2 0.15"/>
                  <geom name="lip_lower_left" size="0.004 0.0128 0.0048"
                        pos="0.0295 0.0035 -0.0065" euler="0 0 0.29" material="lip"/>
                </body>
                <body name="lip_lower_center_link">
                  <inertial pos="0.036 0 -0.008" mass="0.004" diaginertia="5e-7 5e-7 5e-7"/>
                  <joint name="lip_lower_center" class="lip" axis="0 -1 0" range="-0.2 0.15"/>
                  <geom name="lip_lower_center" size="0.0045 0.014 0.005"
                        pos="0.036 0 -0.008" material="lip"/>
                </body>
                <body name="lip_lower_right_link" pos="0 -0.014 0">
                  <inertial pos="0.034 0 -0.008" mass="0.004" diaginertia="5e-7 5e-7 5e-7"/>
                  <joint name="lip_lower_right" class="lip" axis="0 -1 0" range="-0.2 0.15"/>
                  <geom name="lip_lower_right" size="0.004 0.0128 0.0048"
                        pos="0.0295 -0.0035 -0.0065" euler="0 0 -0.29" material="lip"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="neck_lower_pitch_act" joint="neck_lower_pitch" class="neck"/>
    <position name="neck_lower_roll_act" joint="neck_lower_roll" class="neck"/>
    <position name="neck_yaw_act" joint="neck_yaw" class="neck"/>
    <position name="neck_upper_pitch_act" joint="neck_upper_pitch" class="neck"/>
    <position name="neck_upper_roll_act" joint="neck_upper_roll" class="neck"/>
    <position name="eye_left_yaw_act" joint="eye_left_yaw" class="eye"/>
    <position name="eye_left_pitch_act" joint="eye_left_pitch" class="eye"/>
    <position name="eye_right_yaw_act" joint="eye_right_yaw" class="eye"/>
    <position name="eye_right_pitch_act" joint="eye_right_pitch" class="eye"/>
    <position name="lid_upper_left_act" joint="lid_upper_left" class="lid"/>
    <position name="lid_lower_left_act" joint="lid_lower_left" class="lid"/>
    <position name="lid_upper_right_act" joint="lid_upper_right" class="lid"/>
    <position name="lid_lower_right_act" joint="lid_lower_right" class="lid"/>
    <position name="brow_inner_left_act" joint="brow_inner_left" class="brow"/>
    <position name="brow_outer_left_act" joint="brow_outer_left" class="brow"/>
    <position name="brow_inner_right_act" joint="brow_inner_right" class="brow"/>
    <position name="brow_outer_right_act" joint="brow_outer_right" class="brow"/>
    <position name="nose_wrinkle_act" joint="nose_wrinkle" class="nose"/>
    <position name="lip_pucker_upper_act" joint="lip_pucker_upper" class="lip"/>
    <position name="lip_upper_left_act" joint="lip_upper_left" class="lip"/>
    <position name="lip_upper_center_act" joint="lip_upper_center" class="lip"/>
    <position name="lip_upper_right_act" joint="lip_upper_right" class="lip"/>
    <position name="lip_corner_left_stretch_act" joint="lip_corner_left_stretch" class="lip"/>
    <position name="lip_corner_left_raise_act" joint="lip_corner_left_raise" class="lip"/>
    <position name="lip_corner_right_stretch_act" joint="lip_corner_right_stretch" class="lip"/>
    <position name="lip_corner_right_raise_act" joint="lip_corner_right_raise" class="lip"/>
    <position name="jaw_pitch_act" joint="jaw_pitch" class="jaw"/>
    <position name="jaw_yaw_act" joint="jaw_yaw" class="jaw"/>
    <position name="lip_pucker_lower_act" joint="lip_pucker_lower" class="lip"/>
    <position name="lip_lower_left_act" joint="lip_lower_left" class="lip"/>
    <position name="lip_lower_center_act" joint="lip_lower_center" class="lip"/>
    <position name="lip_lower_right_act" joint="lip_lower_right" class="lip"/>
  </actuator>
</mujoco>
