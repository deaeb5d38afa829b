within COCrIP.Components;
block EndStop "Smooth end stop: stiff penalty spring with contact damping beyond the angle limits, continuous"
  parameter Units.Angle phi_max = 35*Units.pi/180 "Upper limit angle (35 deg)";
  parameter Units.Angle phi_min = -35*Units.pi/180 "Lower limit angle (-35 deg)";
  parameter Units.RotationalSpringConstant c(min = 0) = 200 "Penalty stiffness beyond a limit";
  parameter Real lambda(unit="N.m.s/rad2", min = 0) = 150 "Contact damping per unit penetration (Hunt-Crossley); zero at first contact, so the torque is continuous";
  input Units.Angle phi "Joint angle";
  input Units.AngularVelocity w "Joint speed";
  output Units.Torque tau "Torque of the stop acting on the joint";
  Units.Angle pen_max "Penetration beyond phi_max (>= 0)";
  Units.Angle pen_min "Penetration beyond phi_min (>= 0)";
equation
  pen_max = max(phi - phi_max, 0);
  pen_min = max(phi_min - phi, 0);
  // Outer max(., 0): the stop pushes, never pulls, also while separating fast.
  tau = max(pen_min*(c - lambda*w), 0) - max(pen_max*(c + lambda*w), 0);
end EndStop;
