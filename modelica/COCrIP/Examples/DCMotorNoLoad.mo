within COCrIP.Examples;
model DCMotorNoLoad "Bare DC motor on constant voltage, no load: w -> (kt*V - R*tau_c)/(kt*ke + R*b); with tau_c = 0 a linear 2nd-order step response"
  parameter Units.Voltage V = 12 "Constant terminal voltage";
  Components.DCMotor motor "Motor with default parameters, shaft free";
  Components.SignalVoltage source "Voltage source";
  Components.Ground ground "Ground";
  output Units.AngularVelocity w "Rotor speed";
  output Units.Current i "Motor current";
equation
  connect(source.p, motor.p);
  connect(source.n, motor.n);
  connect(ground.p, source.n);
  source.v_cmd = V;
  w = motor.w;
  i = motor.i;
end DCMotorNoLoad;
