within COCrIP.Components;
model SpringDamper "Linear torsion spring and damper in parallel between two flanges"
  extends Interfaces.PartialTwoFlanges;
  parameter Units.RotationalSpringConstant c(min = 0) = 6.0 "Torsional stiffness";
  parameter Units.RotationalDampingConstant d(min = 0) = 0.02 "Torsional damping";
  Units.Angle phi_rel(start = 0, fixed = true) "Relative angle phi_b - phi_a (integrated from the flange speeds)";
  Units.AngularVelocity w_rel "Relative speed w_b - w_a";
  Units.Torque tau "Torque transmitted from flange_a to flange_b";
equation
  w_rel = flange_b.w - flange_a.w;
  der(phi_rel) = w_rel;
  tau = c*phi_rel + d*w_rel;
  flange_b.tau = tau;
  flange_a.tau = -tau;
end SpringDamper;
