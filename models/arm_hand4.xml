<!--
  graspsim arm + four-fingered hand: the arm of models/arm_hand.xml (joints a1..a7,
  same links, ranges and motors) carrying a four-fingered hand: a thumb (finger 1)
  at palm +x opposing three fingers (2, 3, 4) in a row at palm -x, 3 hinge joints
  per finger (f{i}_spread about the palm normal, f{i}_prox and f{i}_dist flexing).

  Differences from the three-fingered hand: palm box 14 x 12 x 3 cm (0.9 kg),
  finger bases at palm x = +-0.055 m (fingers 2, 3, 4 at y = +0.04, 0, -0.04 m),
  proximal link 6 cm, distal 4.5 cm to the tip centre, tip spheres of radius 8 mm,
  torque limits (actuator forcerange) spread +-0.8, prox +-1.2, dist +-0.8 N m.

  Conventions (the same as arm_hand.xml, so graspsim finds everything by name):
    * site "palm": centre of the palm surface, +z = palm normal toward the
      object (approach), +x toward finger 1's base (the thumb).
    * sites "tip1".."tip4": at the CENTRE of each fingertip sphere "tip{i}_geom".
    * every finger joint has a motor actuator of the same name whose
      forcerange is that joint's torque limit.
  Units: metres, kilograms, radians, newton-metres.
  Collision filtering: hand geoms contype 2, arm geoms 4, conaffinity 0.
-->
<mujoco model="graspsim_arm_hand4">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81"/>

  <default>
    <joint damping="0.5" armature="0.01"/>
    <geom contype="0" conaffinity="0" rgba="0.75 0.75 0.78 1"/>
    <default class="arm">
      <geom contype="4" conaffinity="0" rgba="0.95 0.55 0.15 1"/>
    </default>
    <default class="hand">
      <joint damping="0.05" armature="0.001"/>
      <geom contype="2" conaffinity="0" rgba="0.25 0.25 0.28 1"/>
      <default class="tip">
        <geom type="sphere" size="0.008" rgba="0.85 0.2 0.2 1"/>
      </default>
    </default>
    <default class="spread_motor">
      <motor forcerange="-0.8 0.8" ctrlrange="-0.8 0.8" gear="1"/>
    </default>
    <default class="prox_motor">
      <motor forcerange="-1.2 1.2" ctrlrange="-1.2 1.2" gear="1"/>
    </default>
    <default class="dist_motor">
      <motor forcerange="-0.8 0.8" ctrlrange="-0.8 0.8" gear="1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0.5 -1 2" dir="-0.3 0.6 -1"/>
    <geom name="floor" type="plane" size="1.5 1.5 0.01" rgba="0.9 0.9 0.9 1"/>

    <body name="link0">
      <inertial pos="0 0 0.07" mass="5" diaginertia="0.05 0.05 0.03"/>
      <geom class="arm" type="cylinder" size="0.09 0.07" pos="0 0 0.07"/>
      <body name="link1" pos="0 0 0.1575">
        <inertial pos="0 -0.03 0.12" mass="4" diaginertia="0.1 0.09 0.02"/>
        <joint name="a1" axis="0 0 1" range="-2.967 2.967"/>
        <geom class="arm" type="capsule" size="0.07" fromto="0 0 0 0 0 0.2025"/>
        <body name="link2" pos="0 0 0.2025">
          <inertial pos="0 0.03 0.08" mass="4" diaginertia="0.05 0.05 0.015"/>
          <joint name="a2" axis="0 1 0" range="-2.094 2.094"/>
          <geom class="arm" type="capsule" size="0.065" fromto="0 0 0 0 0 0.2045"/>
          <body name="link3" pos="0 0 0.2045">
            <inertial pos="0 0.03 0.13" mass="3" diaginertia="0.08 0.075 0.01"/>
            <joint name="a3" axis="0 0 1" range="-2.967 2.967"/>
            <geom class="arm" type="capsule" size="0.06" fromto="0 0 0 0 0 0.2155"/>
            <body name="link4" pos="0 0 0.2155">
              <inertial pos="0 0.067 0.034" mass="2.7" diaginertia="0.03 0.01 0.029"/>
              <joint name="a4" axis="0 1 0" range="-2.094 2.094"/>
              <geom class="arm" type="capsule" size="0.06" fromto="0 0 0 0 0 0.1845"/>
              <body name="link5" pos="0 0 0.1845">
                <inertial pos="0 0.021 0.076" mass="1.7" diaginertia="0.02 0.018 0.005"/>
                <joint name="a5" axis="0 0 1" range="-2.967 2.967"/>
                <geom class="arm" type="capsule" size="0.055" fromto="0 0 0 0 0 0.2155"/>
                <body name="link6" pos="0 0 0.2155">
                  <inertial pos="0 0.0006 0.0004" mass="1.8" diaginertia="0.005 0.0036 0.0047"/>
                  <joint name="a6" axis="0 1 0" range="-2.094 2.094"/>
                  <geom class="arm" type="capsule" size="0.055" fromto="0 0 0 0 0 0.081"/>
                  <body name="link7" pos="0 0 0.081">
                    <inertial pos="0 0 0.02" mass="0.3" diaginertia="0.001 0.001 0.001"/>
                    <joint name="a7" axis="0 0 1" range="-3.054 3.054"/>
                    <geom class="arm" type="cylinder" size="0.04 0.02" pos="0 0 0.02"/>

                    <!-- hand: palm surface 0.07 m above the flange (as in arm_hand.xml), turned so
                         that palm +x (the thumb) points to world +z at the home pose -->
                    <body name="palm_body" pos="0 0 0.04" quat="0 0 0 1" childclass="hand">
                      <inertial pos="0 0 0.015" mass="0.9" diaginertia="0.0014 0.0013 0.0018"/>
                      <geom name="palm_geom" type="box" size="0.07 0.06 0.015" pos="0 0 0.015"/>
                      <site name="palm" pos="0 0 0.03" size="0.005" rgba="0 0.6 1 1"/>

                      <!-- finger 1 (thumb) at palm +x; local +x of its base points inward (-x) -->
                      <body name="f1_base" pos="0.055 0 0.03" quat="0 0 0 1">
                        <inertial pos="0 0 0.01" mass="0.05" diaginertia="1.5e-5 1.5e-5 1e-5"/>
                        <joint name="f1_spread" axis="0 0 1" range="-1.571 1.571"/>
                        <geom type="cylinder" size="0.011 0.01" pos="0 0 0.01"/>
                        <body name="f1_proximal" pos="0 0 0.02">
                          <inertial pos="0 0 0.03" mass="0.055" diaginertia="2.2e-5 2.2e-5 2.5e-6"/>
                          <joint name="f1_prox" axis="0 1 0" range="-1.2 2.0"/>
                          <geom name="f1_prox_geom" type="capsule" size="0.008" fromto="0 0 0 0 0 0.06"/>
                          <body name="f1_distal" pos="0 0 0.06">
                            <inertial pos="0 0 0.022" mass="0.035" diaginertia="8e-6 8e-6 1.2e-6"/>
                            <joint name="f1_dist" axis="0 1 0" range="-0.4 2.0"/>
                            <geom name="f1_dist_geom" type="capsule" size="0.007" fromto="0 0 0 0 0 0.04"/>
                            <geom name="tip1_geom" class="tip" pos="0 0 0.045"/>
                            <site name="tip1" pos="0 0 0.045" size="0.003" rgba="1 1 0 1"/>
                          </body>
                        </body>
                      </body>

                      <!-- finger 2 at palm -x, +y; local +x points inward (+x) -->
                      <body name="f2_base" pos="-0.055 0.04 0.03">
                        <inertial pos="0 0 0.01" mass="0.05" diaginertia="1.5e-5 1.5e-5 1e-5"/>
                        <joint name="f2_spread" axis="0 0 1" range="-1.75 1.75"/>
                        <geom type="cylinder" size="0.011 0.01" pos="0 0 0.01"/>
                        <body name="f2_proximal" pos="0 0 0.02">
                          <inertial pos="0 0 0.03" mass="0.055" diaginertia="2.2e-5 2.2e-5 2.5e-6"/>
                          <joint name="f2_prox" axis="0 1 0" range="-1.2 2.0"/>
                          <geom name="f2_prox_geom" type="capsule" size="0.008" fromto="0 0 0 0 0 0.06"/>
                          <body name="f2_distal" pos="0 0 0.06">
                            <inertial pos="0 0 0.022" mass="0.035" diaginertia="8e-6 8e-6 1.2e-6"/>
                            <joint name="f2_dist" axis="0 1 0" range="-0.4 2.0"/>
                            <geom name="f2_dist_geom" type="capsule" size="0.007" fromto="0 0 0 0 0 0.04"/>
                            <geom name="tip2_geom" class="tip" pos="0 0 0.045"/>
                            <site name="tip2" pos="0 0 0.045" size="0.003" rgba="1 1 0 1"/>
                          </body>
                        </body>
                      </body>

                      <!-- finger 3 at palm -x, middle -->
                      <body name="f3_base" pos="-0.055 0 0.03">
                        <inertial pos="0 0 0.01" mass="0.05" diaginertia="1.5e-5 1.5e-5 1e-5"/>
                        <joint name="f3_spread" axis="0 0 1" range="-1.75 1.75"/>
                        <geom type="cylinder" size="0.011 0.01" pos="0 0 0.01"/>
                        <body name="f3_proximal" pos="0 0 0.02">
                          <inertial pos="0 0 0.03" mass="0.055" diaginertia="2.2e-5 2.2e-5 2.5e-6"/>
                          <joint name="f3_prox" axis="0 1 0" range="-1.2 2.0"/>
                          <geom name="f3_prox_geom" type="capsule" size="0.008" fromto="0 0 0 0 0 0.06"/>
                          <body name="f3_distal" pos="0 0 0.06">
                            <inertial pos="0 0 0.022" mass="0.035" diaginertia="8e-6 8e-6 1.2e-6"/>
                            <joint name="f3_dist" axis="0 1 0" range="-0.4 2.0"/>
                            <geom name="f3_dist_geom" type="capsule" size="0.007" fromto="0 0 0 0 0 0.04"/>
                            <geom name="tip3_geom" class="tip" pos="0 0 0.045"/>
                            <site name="tip3" pos="0 0 0.045" size="0.003" rgba="1 1 0 1"/>
                          </body>
                        </body>
                      </body>

                      <!-- finger 4 at palm -x, -y -->
                      <body name="f4_base" pos="-0.055 -0.04 0.03">
                        <inertial pos="0 0 0.01" mass="0.05" diaginertia="1.5e-5 1.5e-5 1e-5"/>
                        <joint name="f4_spread" axis="0 0 1" range="-1.75 1.75"/>
                        <geom type="cylinder" size="0.011 0.01" pos="0 0 0.01"/>
                        <body name="f4_proximal" pos="0 0 0.02">
                          <inertial pos="0 0 0.03" mass="0.055" diaginertia="2.2e-5 2.2e-5 2.5e-6"/>
                          <joint name="f4_prox" axis="0 1 0" range="-1.2 2.0"/>
                          <geom name="f4_prox_geom" type="capsule" size="0.008" fromto="0 0 0 0 0 0.06"/>
                          <body name="f4_distal" pos="0 0 0.06">
                            <inertial pos="0 0 0.022" mass="0.035" diaginertia="8e-6 8e-6 1.2e-6"/>
                            <joint name="f4_dist" axis="0 1 0" range="-0.4 2.0"/>
                            <geom name="f4_dist_geom" type="capsule" size="0.007" fromto="0 0 0 0 0 0.04"/>
                            <geom name="tip4_geom" class="tip" pos="0 0 0.045"/>
                            <site name="tip4" pos="0 0 0.045" size="0.003" rgba="1 1 0 1"/>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <keyframe>
    <!-- palm at (0.65, 0, 0.55) m facing world +x, thumb up; fingers half closed (as arm_hand.xml) -->
    <key name="home" qpos="0 0.374 0 1.723 0 -0.526 0  0 0.6 0.6  0 0.6 0.6  0 0.6 0.6  0 0.6 0.6"/>
  </keyframe>

  <actuator>
    <motor name="a1" joint="a1" forcerange="-320 320" ctrlrange="-320 320"/>
    <motor name="a2" joint="a2" forcerange="-320 320" ctrlrange="-320 320"/>
    <motor name="a3" joint="a3" forcerange="-176 176" ctrlrange="-176 176"/>
    <motor name="a4" joint="a4" forcerange="-176 176" ctrlrange="-176 176"/>
    <motor name="a5" joint="a5" forcerange="-110 110" ctrlrange="-110 110"/>
    <motor name="a6" joint="a6" forcerange="-40 40" ctrlrange="-40 40"/>
    <motor name="a7" joint="a7" forcerange="-40 40" ctrlrange="-40 40"/>
    <motor name="f1_spread" joint="f1_spread" class="spread_motor"/>
    <motor name="f1_prox" joint="f1_prox" class="prox_motor"/>
    <motor name="f1_dist" joint="f1_dist" class="dist_motor"/>
    <motor name="f2_spread" joint="f2_spread" class="spread_motor"/>
    <motor name="f2_prox" joint="f2_prox" class="prox_motor"/>
    <motor name="f2_dist" joint="f2_dist" class="dist_motor"/>
    <motor name="f3_spread" joint="f3_spread" class="spread_motor"/>
    <motor name="f3_prox" joint="f3_prox" class="prox_motor"/>
    <motor name="f3_dist" joint="f3_dist" class="dist_motor"/>
    <motor name="f4_spread" joint="f4_spread" class="spread_motor"/>
    <motor name="f4_prox" joint="f4_prox" class="prox_motor"/>
    <motor name="f4_dist" joint="f4_dist" class="dist_motor"/>
  </actuator>
</mujoco>
