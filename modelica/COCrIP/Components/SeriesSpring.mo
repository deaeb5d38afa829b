within COCrIP.Components;
model SeriesSpring "Series elastic element: spring-damper from an inner shaft (flange) to an outer shaft whose angle and speed are given signals"
  parameter Real c(unit="N.m/rad", min = 1e-60) = 6.0 "Torsional stiffness of the series springs referred to the hinge";
  parameter Real d(unit="N.m.s/rad", min = 0) = 0.02 "Damping of the series springs referred to the hinge";
  Interfaces.Flange flange_a "Inner shaft (driven by the gearbox)";
  input Real phi_b(unit="rad") "Outer shaft (hinge) angle";
  input Real w_b(unit="rad/s") "Outer shaft (hinge) speed";
  Real phi_a(unit="rad", start = 0, fixed = true) "Inner shaft angle";
  Real phi_rel(unit="rad") "Spring deflection phi_a - phi_b";
  Real w_rel(unit="rad/s") "Deflection rate w_a - w_b";
  output Real tau(unit="N.m") "Spring torque acting on the outer shaft (positive drives phi_b up)";
equation
  der(phi_a) = flange_a.w;
  // Deflection from the inner angle and the given hinge angle (not integrated from speeds),
  // so it cannot drift away from the hinge angle of the robot model.
  phi_rel = phi_a - phi_b;
  w_rel = flange_a.w - w_b;
  tau = c*phi_rel + d*w_rel;
  flange_a.tau = tau;
end SeriesSpring;
