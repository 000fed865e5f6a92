<!-- A Franka Panda (7 arm joints, hand rigidly attached, fingers closed) written by hand for
     blfcontrol's tests and examples, independently of the example-robot-data URDF that the
     controller's model is built from. It plays the real arm:

     - kinematics from Franka's published (modified Denavit-Hartenberg) parameters:
       d1 = 0.333, d3 = 0.316, a4 = 0.0825, a5 = -0.0825, d5 = 0.384, a7 = 0.088, flange 0.107 m,
       the hand turned by -45 deg about the flange axis;
     - inertial parameters deliberately unlike the URDF's, as identified values differ from CAD:
       masses within -15 %..+30 %, centres of mass moved by up to 2 cm, principal inertias
       rescaled, a heavier hand (0.95 kg);
     - what a URDF does not describe: rotor inertia reflected through the gears (armature
       0.1 kg m^2 on the shoulder and elbow, 0.05 on the wrist), viscous damping 1 N m s/rad,
       dry (Coulomb) friction as MuJoCo's frictionloss (0.8 N m on joints 1-4, 0.4 on 5-7), and
       the joint ranges of the data sheet;
     - one torque motor per joint with Franka's torque limits (87 / 12 N m) as ctrlrange. -->
<mujoco model="panda_independent">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast" gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="1.0"/>
  </default>
  <worldbody>
    <body name="link0">
      <inertial pos="-0.04 0 0.05" mass="0.7" diaginertia="0.0035 0.0042 0.0045"/>
      <body name="link1" pos="0 0 0.333">
        <inertial pos="0.004 0.0 -0.055" mass="5.4" diaginertia="0.75 0.74 0.012"/>
        <joint name="panda_joint1" range="-2.8973 2.8973" armature="0.1" frictionloss="0.8"/>
        <body name="link2" quat="0.7071067811865476 -0.7071067811865476 0 0">
          <inertial pos="-0.004 -0.035 0.005" mass="0.75" diaginertia="0.009 0.032 0.028"/>
          <joint name="panda_joint2" range="-1.7628 1.7628" armature="0.1" frictionloss="0.8"/>
          <body name="link3" pos="0 -0.316 0" quat="0.7071067811865476 0.7071067811865476 0 0">
            <inertial pos="0.03 0.042 -0.07" mass="3.6" diaginertia="0.042 0.040 0.012"/>
            <joint name="panda_joint3" range="-2.8973 2.8973" armature="0.1" frictionloss="0.8"/>
            <body name="link4" pos="0.0825 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
              <inertial pos="-0.05 0.10 0.03" mass="3.3" diaginertia="0.028 0.021 0.031"/>
              <joint name="panda_joint4" range="-3.0718 -0.0698" armature="0.1" frictionloss="0.8"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
                <inertial pos="-0.013 0.045 -0.04" mass="1.4" diaginertia="0.039 0.032 0.010"/>
                <joint name="panda_joint5" range="-2.8973 2.8973" armature="0.05" frictionloss="0.4"/>
                <body name="link6" quat="0.7071067811865476 0.7071067811865476 0 0">
                  <inertial pos="0.055 -0.012 -0.012" mass="1.5" diaginertia="0.0024 0.0048 0.0060"/>
                  <joint name="panda_joint6" range="-0.0175 3.7525" armature="0.05" frictionloss="0.4"/>
                  <body name="link7" pos="0.088 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                    <inertial pos="0.012 -0.005 0.065" mass="0.85" diaginertia="0.014 0.011 0.0055"/>
                    <joint name="panda_joint7" range="-2.8973 2.8973" armature="0.05" frictionloss="0.4"/>
                    <body name="hand" pos="0 0 0.107" quat="0.9238795325112867 0 0 -0.3826834323650898">
                      <inertial pos="-0.005 0 0.04" mass="0.95" diaginertia="0.0013 0.0030 0.0021"/>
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
  <actuator>
    <motor name="m1" joint="panda_joint1" gear="1" ctrlrange="-87 87"/>
    <motor name="m2" joint="panda_joint2" gear="1" ctrlrange="-87 87"/>
    <motor name="m3" joint="panda_joint3" gear="1" ctrlrange="-87 87"/>
    <motor name="m4" joint="panda_joint4" gear="1" ctrlrange="-87 87"/>
    <motor name="m5" joint="panda_joint5" gear="1" ctrlrange="-12 12"/>
    <motor name="m6" joint="panda_joint6" gear="1" ctrlrange="-12 12"/>
    <motor name="m7" joint="panda_joint7" gear="1" ctrlrange="-12 12"/>
  </actuator>
</mujoco>
