within COCrIP.Examples;
model SEAPositionStep "HingeSEA in position mode driving a hinge inertia to q_set (inside the 35 deg limit): q -> q_set"
  parameter Units.Angle q_set = 0.3 "Hinge angle setpoint (17 deg)";
  parameter Units.Inertia J_hinge = 1.2e-4 "Hinge load inertia (half module, 0.075 kg over 0.07 m)";
  parameter Units.RotationalDampingConstant b_hinge = 1.0e-3 "Hinge viscous friction";
  Actuators.HingeSEA sea(positionControl = true, K_p_pos = 1.0, K_d_pos = 0.05) "Hinge SEA in position mode, a softer position loop than the robot's (SEAEndStop's equilibrium then lies well inside the stop's penetration)";
  Units.Angle q(start = 0, fixed = true) "Hinge angle";
  Units.AngularVelocity dq(start = 0, fixed = true) "Hinge speed";
  output Units.Angle q_out "Hinge angle";
  output Units.Torque tau_hinge "Torque on the hinge";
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
