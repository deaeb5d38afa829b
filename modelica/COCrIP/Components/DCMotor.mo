within COCrIP.Components;
model DCMotor "Brushed DC motor: armature R-L, back-EMF, rotor inertia, viscous and smooth Coulomb friction"
  extends Interfaces.PartialTwoPin(i(start = 0, fixed = true));
  parameter Real R(unit="Ohm", min = 1e-60) = 2.0 "Armature resistance (terminal, incl. brushes)";
  parameter Real L(unit="H", min = 1e-60) = 1.0e-3 "Armature inductance";
  parameter Real kt(unit="N.m/A", min = 1e-60) = 0.010 "Torque constant";
  parameter Real ke(unit="V.s/rad", min = 1e-60) = 0.010 "Back-EMF constant (equal to kt in SI for an ideal machine)";
  parameter Real J(unit="kg.m2", min = 1e-60) = 5.0e-7 "Rotor inertia (incl. everything rigidly attached on the motor side)";
  parameter Real b(unit="N.m.s/rad", min = 0) = 8.0e-7 "Viscous friction coefficient (bearings, brushes)";
  parameter Real tau_c(unit="N.m", min = 0) = 1.2e-3 "Coulomb friction torque";
  parameter Real w_c(unit="rad/s", min = 1e-60) = 10.0 "Speed scale of the tanh regularisation of Coulomb friction (tanh(1) = 76 % of tau_c at w_c)";
  Interfaces.Flange flange "Rotor shaft";
  Real w(unit="rad/s", start = 0, fixed = true) "Rotor speed";
  Real tau_el(unit="N.m") "Electromagnetic torque kt*i";
  Real tau_fric(unit="N.m") "Friction torque opposing rotation";
equation
  L*der(i) = v - R*i - ke*w;
  tau_el = kt*i;
  // Coulomb part regularised: continuous through zero speed, no events; slope tau_c/w_c at rest.
  tau_fric = b*w + tau_c*tanh(w/w_c);
  J*der(w) = tau_el - tau_fric + flange.tau;
  flange.w = w;
end DCMotor;
