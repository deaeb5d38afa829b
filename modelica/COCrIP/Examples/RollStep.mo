within COCrIP.Examples;
model RollStep "RollMotor position step of 1 rad against a constant load: speed limited to w_max, phi -> phi_set exactly (integral action in the velocity loop)"
  parameter Units.Angle phi_set = 1.0 "Roll angle setpoint";
  parameter Units.Torque tau_L = 0.2 "Constant load torque";
  Actuators.RollMotor roll "Roll actuator in position mode";
  output Units.Angle phi "Roll angle";
  output Units.AngularVelocity w "Roll speed";
  output Units.Current i "Motor current";
equation
  roll.phi_ref = phi_set;
  roll.w_ref = 0;
  roll.tau_load = tau_L;
  phi = roll.phi;
  w = roll.w;
  i = roll.i;
end RollStep;
