within COCrIP.Examples;
model SEAPositionStep "HingeSEA in position mode driving a hinge inertia to q_set (inside the 35 deg limit): q -> q_set"
  parameter Real q_set(unit="rad") = 0.3 "Hinge angle setpoint (17 deg)";
  parameter Real J_hinge(unit="kg.m2") = 1.2e-4 "Hinge load inertia (half module, 0.075 kg over 0.07 m)";
  parameter Real b_hinge(unit="N.m.s/rad") = 1.0e-3 "Hinge viscous friction";
  Actuators.HingeSEA sea(positionControl = true) "Hinge SEA in position mode";
  Real q(unit="rad", start = 0, fixed = true) "Hinge angle";
  Real dq(unit="rad/s", start = 0, fixed = true) "Hinge speed";
  output Real q_out(unit="rad") "Hinge angle";
  output Real tau_hinge(unit="N.m") "Torque on the hinge";
equation
  der(q) = dq;
  J_hinge*der(dq) = sea.tau_hinge - b_hinge*dq;
  sea.q = q;
  sea.dq = dq;
  sea.q_ref = q_set;
  sea.tau_ref = 0;
  q_out = q;
  tau_hinge = sea.tau_hinge;
end SEAPositionStep;
