<!-- inverse_rl's CustomAnt-v0 as its ant_env.py builds it (ant_env(gear=30), lines 7-89): RK4
     (line 10), every geom with MuJoCo's default contype 1 against the floor's conaffinity 1
     (lines 21, 25), six eye and brow capsules of the default density 5 (lines 36-42), gear 30,
     geom friction (1.5, 0.5, 0.5), margin 0.01. No foot spheres: the ankle capsules' ends touch
     the floor, as there. -->
<mujoco model="custom_ant">
  <compiler angle="degree" coordinate="local" inertiafromgeom="true"/>
  <option timestep="0.01" integrator="RK4" iterations="1" ls_iterations="4"/>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom contype="1" conaffinity="0" condim="3" density="5.0" friction="1.5 0.5 0.5"
          margin="0.01" rgba="0.8 0.6 0.4 1"/>
  </default>
  <worldbody>
    <light cutoff="100" diffuse="1 1 1" dir="0 0 -1.3" directional="true" exponent="1"
           pos="0 0 1.3" specular=".1 .1 .1"/>
    <geom name="floor" type="plane" conaffinity="1" condim="3" pos="0 0 0" size="40 40 40"
          rgba="0.8 0.9 0.8 1"/>
    <body name="torso" pos="0 0 0.75">
      <geom name="torso_geom" type="sphere" pos="0 0 0" size="0.25"/>
      <geom name="eye1" type="capsule" fromto="0.07 0 0.1 0.07 -0.21 0.1" size="0.03" rgba="1 1 1 1"/>
      <geom name="eye1_" type="capsule" fromto="0.07 0 0.1 0.07 -0.23 0.1" size="0.02" rgba="0 0 0 1"/>
      <geom name="eye2" type="capsule" fromto="-0.07 0 0.1 -0.07 -0.21 0.1" size="0.03" rgba="1 1 1 1"/>
      <geom name="eye2_" type="capsule" fromto="-0.07 0 0.1 -0.07 -0.23 0.1" size="0.02" rgba="0 0 0 1"/>
      <geom name="brow1" type="capsule" fromto="0.04 -0.21 0.17 0.1 -0.21 0.2" size="0.02" rgba="0 0 0 1"/>
      <geom name="brow2" type="capsule" fromto="-0.04 -0.21 0.17 -0.1 -0.21 0.2" size="0.02" rgba="0 0 0 1"/>
      <joint name="root" type="free" armature="0" damping="0" limited="false" margin="0.01"
             pos="0 0 0"/>
      <body name="front_left_leg" pos="0 0 0">
        <geom name="aux_1_geom" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
        <body name="aux_1" pos="0.2 0.2 0">
          <joint name="hip_1" type="hinge" axis="0 0 1" pos="0 0 0" range="-30 30"/>
          <geom name="left_leg_geom" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
          <body pos="0.2 0.2 0">
            <joint name="ankle_1" type="hinge" axis="-1 1 0" pos="0 0 0" range="30 70"/>
            <geom name="left_ankle_geom" type="capsule" fromto="0 0 0 0.4 0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="front_right_leg" pos="0 0 0">
        <geom name="aux_2_geom" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
        <body name="aux_2" pos="-0.2 0.2 0">
          <joint name="hip_2" type="hinge" axis="0 0 1" pos="0 0 0" range="-30 30"/>
          <geom name="right_leg_geom" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
          <body pos="-0.2 0.2 0">
            <joint name="ankle_2" type="hinge" axis="1 1 0" pos="0 0 0" range="-70 -30"/>
            <geom name="right_ankle_geom" type="capsule" fromto="0 0 0 -0.4 0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="back_leg" pos="0 0 0">
        <geom name="aux_3_geom" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
        <body name="aux_3" pos="-0.2 -0.2 0">
          <joint name="hip_3" type="hinge" axis="0 0 1" pos="0 0 0" range="-30 30"/>
          <geom name="back_leg_geom" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
          <body pos="-0.2 -0.2 0">
            <joint name="ankle_3" type="hinge" axis="-1 1 0" pos="0 0 0" range="-70 -30"/>
            <geom name="third_ankle_geom" type="capsule" fromto="0 0 0 -0.4 -0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="right_back_leg" pos="0 0 0">
        <geom name="aux_4_geom" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
        <body name="aux_4" pos="0.2 -0.2 0">
          <joint name="hip_4" type="hinge" axis="0 0 1" pos="0 0 0" range="-30 30"/>
          <geom name="rightback_leg_geom" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
          <body pos="0.2 -0.2 0">
            <joint name="ankle_4" type="hinge" axis="1 1 0" pos="0 0 0" range="30 70"/>
            <geom name="fourth_ankle_geom" type="capsule" fromto="0 0 0 0.4 -0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="hip_4" ctrllimited="true" ctrlrange="-1 1" gear="30"/>
    <motor joint="ankle_4" ctrllimited="true" ctrlrange="-1 1" gear="30"/>
    <motor joint="hip_1" ctrllimited="true" ctrlrange="-1 1" gear="30"/>
    <motor joint="ankle_1" ctrllimited="true" ctrlrange="-1 1" gear="30"/>
    <motor joint="hip_2" ctrllimited="true" ctrlrange="-1 1" gear="30"/>
    <motor joint="ankle_2" ctrllimited="true" ctrlrange="-1 1" gear="30"/>
    <motor joint="hip_3" ctrllimited="true" ctrlrange="-1 1" gear="30"/>
    <motor joint="ankle_3" ctrllimited="true" ctrlrange="-1 1" gear="30"/>
  </actuator>
</mujoco>
