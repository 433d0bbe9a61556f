<mujoco model="arm4">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.001" integrator="RK4"/>
  <worldbody>
    <body name="base" pos="0 0 0">
      <geom type="cylinder" size="0.06 0.05" mass="0" contype="0" conaffinity="0"/>
      <body name="link1" pos="0 0 0.1">
        <joint name="j1" type="hinge" axis="0 0 1" range="-2.9 2.9" damping="0.5" frictionloss="0.2" actuatorfrcrange="-80 80"/>
        <inertial pos="0 0 0.15" mass="3.0" diaginertia="0.03 0.03 0.005"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.04" contype="0" conaffinity="0"/>
        <body name="link2" pos="0 0 0.3">
          <joint name="j2" type="hinge" axis="0 1 0" range="-2.0 2.0"/>
          <inertial pos="0.2 0 0" mass="2.0" fullinertia="0.004 0.03 0.03 0.001 0 0"/>
          <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.035" contype="0" conaffinity="0"/>
          <body name="link3" pos="0.4 0 0">
            <joint name="j3" type="hinge" axis="0 1 0" range="-2.5 2.5"/>
            <inertial pos="0.15 0 0.01" mass="1.2" diaginertia="0.002 0.012 0.012"/>
            <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" contype="0" conaffinity="0"/>
            <body name="link4" pos="0.3 0 0">
              <joint name="j4" type="slide" axis="1 0 0" range="0 0.1"/>
              <inertial pos="0.02 0 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
              <geom type="box" size="0.03 0.02 0.02" contype="0" conaffinity="0"/>
              <site name="tool" pos="0.05 0 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m2" joint="j2" gear="100" ctrlrange="-0.6 0.6"/>
    <motor name="m3" joint="j3" gear="50" ctrlrange="-1 1"/>
    <motor name="m4" joint="j4" gear="1" ctrlrange="-40 40"/>
  </actuator>
</mujoco>
