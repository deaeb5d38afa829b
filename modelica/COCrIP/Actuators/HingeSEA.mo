within COCrIP.Actuators;
model HingeSEA "Series elastic actuator of a foldable-module hinge: gearmotor, inner shaft, series springs to the hinge; torque loop (cyclic synchronous torque) or outer position loop; continuous end stop at +-35 deg"
  extends Drives.PartialCurrentControlledGearmotor(ratio = 100, tau_max = 1.0, J_load = 1.0e-6);
  parameter Boolean positionControl = false "true: track q_ref with the outer position loop; false: track tau_ref";
  parameter Real c_spring(unit="N.m/rad", min = 1e-60) = 6.0 "Series spring stiffness referred to the hinge (0.167 rad = 9.5 deg deflection at 1 N.m)";
  parameter Real d_spring(unit="N.m.s/rad", min = 0) = 0.02 "Series spring damping referred to the hinge";
  parameter Real K_p_tau(unit="1", min = 1e-60) = 8 "Torque-loop proportional gain";
  parameter Real K_i_tau(unit="1/s", min = 0) = 150 "Torque-loop integral gain";
  parameter Real B_tau(unit="N.m.s/rad", min = 0) = 0.5 "Torque-loop damping on the deflection rate";
  parameter Real K_p_pos(unit="N.m/rad", min = 1e-60) = 1.0 "Position-loop stiffness";
  parameter Real K_i_pos(unit="N.m/(rad.s)", min = 0) = 0 "Position-loop integral gain (0: P loop)";
  parameter Real K_d_pos(unit="N.m.s/rad", min = 0) = 0.05 "Position-loop damping on the hinge speed";
  parameter Real q_max(unit="rad", min = 1e-60, max = 1.5707963267948966) = 0.6108652381980153 "Hinge angle limit (35 deg, both directions)";
  parameter Real c_stop(unit="N.m/rad", min = 0) = 200 "End-stop penalty stiffness";
  parameter Real lambda_stop(unit="N.m.s/rad2", min = 0) = 150 "End-stop contact damping per unit penetration";
  input Real tau_ref(unit="N.m") "Spring torque setpoint (cyclic synchronous torque), used when positionControl = false";
  input Real q_ref(unit="rad") "Hinge angle setpoint, used when positionControl = true";
  input Real q(unit="rad") "Hinge (load) angle from the robot model";
  input Real dq(unit="rad/s") "Hinge speed from the robot model";
  output Real tau_hinge(unit="N.m") "Torque on the hinge: spring torque + end-stop torque";
  output Real tau_spring(unit="N.m") "Series spring torque";
  output Real deflection(unit="rad") "Spring deflection (inner shaft angle - hinge angle)";
  output Real i(unit="A") "Motor current";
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
