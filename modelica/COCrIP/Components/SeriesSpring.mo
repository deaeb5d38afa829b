within COCrIP.Components;
model SeriesSpring "Series elastic element: spring-damper from an inner shaft (flange) to an outer shaft whose angle and speed are given signals"
  parameter Units.RotationalSpringConstant c(min = 1e-60) = 6.0 "Torsional stiffness of the series springs referred to the hinge";
  parameter Units.RotationalDampingConstant d(min = 0) = 0.02 "Damping of the series springs referred to the hinge";
  Interfaces.Flange flange_a "Inner shaft (driven by the gearbox)";
  input Units.Angle phi_b "Outer shaft (hinge) angle";
  input Units.AngularVelocity w_b "Outer shaft (hinge) speed";
  Units.Angle phi_a(start = 0, fixed = true) "Inner shaft angle";
  Units.Angle phi_rel "Spring deflection phi_a - phi_b";
  Units.AngularVelocity w_rel "Deflection rate w_a - w_b";
  output Units.Torque tau "Spring torque acting on the outer shaft (positive drives phi_b up)";
equation
  der(phi_a) = flange_a.w;
  // Deflection from the inner angle and the given hinge angle (not integrated from speeds),
  // so it cannot drift away from the hinge angle of the robot model.
  phi_rel = phi_a - phi_b;
  w_rel = flange_a.w - w_b;
  tau = c*phi_rel + d*w_rel;
  flange_a.tau = tau;
end SeriesSpring;
