within COCrIP.Components;
model DCMotor "Brushed DC motor: armature R-L, back-EMF, rotor inertia, viscous and smooth Coulomb friction"
  extends Interfaces.PartialTwoPin(i(start = 0, fixed = true));
  parameter Units.Resistance R(min = 1e-60) = 2.0 "Armature resistance (terminal, incl. brushes)";
  parameter Units.Inductance L(min = 1e-60) = 1.0e-3 "Armature inductance";
  parameter Units.ElectricalTorqueConstant kt(min = 1e-60) = 0.010 "Torque constant";
  parameter Real ke(unit="V.s/rad", min = 1e-60) = 0.010 "Back-EMF constant (equal to kt in SI for an ideal machine)";
  parameter Units.Inertia J(min = 1e-60) = 5.0e-7 "Rotor inertia (incl. everything rigidly attached on the motor side)";
  parameter Units.RotationalDampingConstant b(min = 0) = 8.0e-7 "Viscous friction coefficient (bearings, brushes)";
  parameter Units.Torque tau_c(min = 0) = 1.2e-3 "Coulomb friction torque";
  parameter Units.AngularVelocity w_c(min = 1e-60) = 10.0 "Speed scale of the tanh regularisation of Coulomb friction (tanh(1) = 76 % of tau_c at w_c)";
  Interfaces.Flange flange "Rotor shaft";
  Units.AngularVelocity w(start = 0, fixed = true) "Rotor speed";
  Units.Torque tau_el "Electromagnetic torque kt*i";
  Units.Torque tau_fric "Friction torque opposing rotation";
equation
  L*der(i) = v - R*i - ke*w;
  tau_el = kt*i;
  // Coulomb part regularised: continuous through zero speed, no events; slope tau_c/w_c at rest.
  tau_fric = b*w + tau_c*tanh(w/w_c);
  J*der(w) = tau_el - tau_fric + flange.tau;
  flange.w = w;
end DCMotor;
