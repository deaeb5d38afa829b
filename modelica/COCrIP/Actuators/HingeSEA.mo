within COCrIP.Actuators;
model HingeSEA "Series elastic actuator of a foldable-module hinge: gearmotor, inner shaft, series springs to the hinge; torque loop (cyclic synchronous torque) or outer position loop; continuous end stop at +-35 deg"
  extends Drives.PartialCurrentControlledGearmotor(ratio = 100, tau_max = 1.0, J_load = 1.0e-6);
  parameter Boolean positionControl = false "true: track q_ref with the outer position loop; false: track tau_ref";
  parameter Units.RotationalSpringConstant c_spring(min = 1e-60) = 6.0 "Series spring stiffness referred to the hinge (0.167 rad = 9.5 deg deflection at 1 N.m)";
  parameter Units.RotationalDampingConstant d_spring(min = 0) = 0.02 "Series spring damping referred to the hinge";
  parameter Real K_p_tau(unit="1", min = 1e-60) = 8 "Torque-loop proportional gain";
  parameter Real K_i_tau(unit="1/s", min = 0) = 150 "Torque-loop integral gain";
  parameter Units.RotationalDampingConstant B_tau(min = 0) = 0.5 "Torque-loop damping on the deflection rate";
  parameter Units.RotationalSpringConstant K_p_pos(min = 1e-60) = 10 "Position-loop stiffness (keeps the wall's clamping moments, about 0.3 N.m, from folding a module by more than a few degrees)";
  parameter Real K_i_pos(unit="N.m/(rad.s)", min = 0) = 0 "Position-loop integral gain (0: P loop)";
  parameter Units.RotationalDampingConstant K_d_pos(min = 0) = 0.2 "Position-loop damping on the hinge speed";
  parameter Units.Angle q_max(min = 1e-60, max = Units.pi/2) = 35*Units.pi/180 "Hinge angle limit (35 deg, both directions)";
  parameter Units.RotationalSpringConstant c_stop(min = 0) = 200 "End-stop penalty stiffness";
  parameter Real lambda_stop(unit="N.m.s/rad2", min = 0) = 150 "End-stop contact damping per unit penetration";
  input Units.Torque tau_ref "Spring torque setpoint (cyclic synchronous torque), used when positionControl = false";
  input Units.Angle q_ref "Hinge angle setpoint, used when positionControl = true";
  input Units.Angle q "Hinge (load) angle from the robot model";
  input Units.AngularVelocity dq "Hinge speed from the robot model";
  output Units.Torque tau_hinge "Torque on the hinge: spring torque + end-stop torque";
  output Units.Torque tau_spring "Series spring torque";
  output Units.Angle deflection "Spring deflection (inner shaft angle - hinge angle)";
  output Units.Current i "Motor current";
  Components.SeriesSpring spring(c = c_spring, d = d_spring) "Series springs between inner and outer shaft";
  Components.EndStop stop(phi_max = q_max, phi_min = -q_max, c = c_stop, lambda = lambda_stop) "Slider stopper of the hinge";
  Drives.TorqueLoop torqueLoop(k_tau = k_t*ratio, K_p = K_p_tau, K_i = K_i_tau, B = B_tau, i_lim = i_max) "Spring torque loop";
  Drives.PositionTorqueLoop posLoop(K_p = K_p_pos, K_i = K_i_pos, K_d = K_d_pos, tau_lim = tau_max) "Outer position loop";
equation
  connect(gear.flange_b, spring.flange_a);
  spring.phi_b = q;
  spring.w_b = dq;
  stop.phi = q;
  stop.w = dq;
  posLoop.q_ref = q_ref;
  posLoop.q_meas = q;
  posLoop.w_meas = dq;
  torqueLoop.tau_ref = if positionControl then posLoop.tau else tau_ref;
  torqueLoop.tau_meas = spring.tau;
  torqueLoop.w_defl = spring.w_rel;
  curLoop.i_ref = torqueLoop.i_ref;
  tau_spring = spring.tau;
  tau_hinge = spring.tau + stop.tau;
  deflection = spring.phi_rel;
  i = motor.i;
  annotation(Documentation(info="<html>
<p>Causality: hinge angle and speed in, hinge torque out (the robot model integrates the
hinge). tau_hinge has direct feedthrough from q and dq (spring and end stop).
With the hinge held (q = dq = 0) the free SEA resonance is sqrt(c_spring/J_out)
(J_out = J_rotor*ratio^2 + J_load = 5.0e-3 kg.m2: 34.6 rad/s, 5.5 Hz); the torque loop
raises and damps it.</p>
</html>"));
end HingeSEA;
