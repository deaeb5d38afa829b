within COCrIP.Components;
model SpringDamper "Linear torsion spring and damper in parallel between two flanges"
  extends Interfaces.PartialTwoFlanges;
  parameter Real c(unit="N.m/rad", min = 0) = 6.0 "Torsional stiffness";
  parameter Real d(unit="N.m.s/rad", min = 0) = 0.02 "Torsional damping";
  Real phi_rel(unit="rad", start = 0, fixed = true) "Relative angle phi_b - phi_a (integrated from the flange speeds)";
  Real w_rel(unit="rad/s") "Relative speed w_b - w_a";
  Real tau(unit="N.m") "Torque transmitted from flange_a to flange_b";
equation
  w_rel = flange_b.w - flange_a.w;
  der(phi_rel) = w_rel;
  tau = c*phi_rel + d*w_rel;
  flange_b.tau = tau;
  flange_a.tau = -tau;
end SpringDamper;
