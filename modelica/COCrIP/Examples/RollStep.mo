within COCrIP.Examples;
model RollStep "RollMotor position step of 1 rad against a constant load: speed limited to w_max, phi -> phi_set exactly (integral action in the velocity loop)"
  parameter Real phi_set(unit="rad") = 1.0 "Roll angle setpoint";
  parameter Real tau_L(unit="N.m") = 0.2 "Constant load torque";
  Actuators.RollMotor roll "Roll actuator in position mode";
  output Real phi(unit="rad") "Roll angle";
  output Real w(unit="rad/s") "Roll speed";
  output Real i(unit="A") "Motor current";
equation
  roll.phi_ref = phi_set;
  roll.w_ref = 0;
  roll.tau_load = tau_L;
  phi = roll.phi;
  w = roll.w;
  i = roll.i;
end RollStep;
