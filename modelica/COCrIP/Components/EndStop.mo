within COCrIP.Components;
block EndStop "Smooth end stop: stiff penalty spring with contact damping beyond the angle limits, continuous"
  parameter Real phi_max(unit="rad") = 0.6108652381980153 "Upper limit angle (35 deg)";
  parameter Real phi_min(unit="rad") = -0.6108652381980153 "Lower limit angle (-35 deg)";
  parameter Real c(unit="N.m/rad", min = 0) = 200 "Penalty stiffness beyond a limit";
  parameter Real lambda(unit="N.m.s/rad2", min = 0) = 150 "Contact damping per unit penetration (Hunt-Crossley); zero at first contact, so the torque is continuous";
  input Real phi(unit="rad") "Joint angle";
  input Real w(unit="rad/s") "Joint speed";
  output Real tau(unit="N.m") "Torque of the stop acting on the joint";
  Real pen_max(unit="rad") "Penetration beyond phi_max (>= 0)";
  Real pen_min(unit="rad") "Penetration beyond phi_min (>= 0)";
equation
  pen_max = max(phi - phi_max, 0);
  pen_min = max(phi_min - phi, 0);
  // Outer max(., 0): the stop pushes, never pulls, also while separating fast.
  tau = max(pen_min*(c - lambda*w), 0) - max(pen_max*(c + lambda*w), 0);
end EndStop;
