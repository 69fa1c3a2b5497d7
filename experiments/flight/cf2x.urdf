<?xml version="1.0" ?>
<!-- gateplan's quadrotor: a Crazyflie 2.x in X configuration, written for this project.
     Physical parameters are those of gym-pybullet-drones' cf2x model (Crazyflie 2.x):
     mass 0.027 kg, arm 0.0397 m, thrust coefficient kf 3.16e-10 N/rpm^2, torque coefficient
     km 7.94e-12 N m/rpm^2, thrust-to-weight 2.25, inertia diag(1.4e-5, 1.4e-5, 2.17e-5) kg m^2,
     ground-effect coefficient 11.36859, propeller radius 2.31348e-2 m, drag coefficients
     9.1785e-7 (x, y) and 10.311e-7 (z). Rotor speeds are in rpm. The simulator reads the
     <properties> element below; PyBullet ignores it. Rotors are drawn as discs; all forces are
     applied by the simulator at the rotor positions, so the model has a single link. -->
<robot name="gateplan_cf2x">
  <properties mass="0.027" arm="0.0397" kf="3.16e-10" km="7.94e-12" thrust2weight="2.25"
              gnd_eff_coeff="11.36859" prop_radius="2.31348e-2"
              drag_coeff_xy="9.1785e-7" drag_coeff_z="10.311e-7"
              collision_radius="0.06" collision_height="0.025"/>
  <material name="body"><color rgba="0.15 0.15 0.2 1"/></material>
  <material name="rotor"><color rgba="0.9 0.3 0.1 1"/></material>
  <material name="rotor_back"><color rgba="0.2 0.6 0.9 1"/></material>
  <link name="base_link">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.027"/>
      <inertia ixx="1.4e-5" ixy="0.0" ixz="0.0" iyy="1.4e-5" iyz="0.0" izz="2.17e-5"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><box size="0.03 0.03 0.012"/></geometry>
      <material name="body"/>
    </visual>
    <visual>
      <origin rpy="0 0 0.785398" xyz="0 0 0"/>
      <geometry><box size="0.0794 0.006 0.004"/></geometry>
      <material name="body"/>
    </visual>
    <visual>
      <origin rpy="0 0 -0.785398" xyz="0 0 0"/>
      <geometry><box size="0.0794 0.006 0.004"/></geometry>
      <material name="body"/>
    </visual>
    <visual>
      <origin rpy="0 0 0" xyz="0.028 -0.028 0.006"/>
      <geometry><cylinder radius="0.0231" length="0.002"/></geometry>
      <material name="rotor"/>
    </visual>
    <visual>
      <origin rpy="0 0 0" xyz="-0.028 -0.028 0.006"/>
      <geometry><cylinder radius="0.0231" length="0.002"/></geometry>
      <material name="rotor_back"/>
    </visual>
    <visual>
      <origin rpy="0 0 0" xyz="-0.028 0.028 0.006"/>
      <geometry><cylinder radius="0.0231" length="0.002"/></geometry>
      <material name="rotor_back"/>
    </visual>
    <visual>
      <origin rpy="0 0 0" xyz="0.028 0.028 0.006"/>
      <geometry><cylinder radius="0.0231" length="0.002"/></geometry>
      <material name="rotor"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.025"/></geometry>
    </collision>
  </link>
</robot>
