within COCrIP.Drives;
block PositionLoop "P position loop with speed feedforward (cyclic synchronous position), output is a speed setpoint"
  parameter Real K_p(unit="1/s", min = 1e-60) = 10 "Position gain (speed setpoint per angle error)";
  input Units.Angle phi_ref "Angle setpoint";
  input Units.Angle phi_meas "Measured angle";
  input Units.AngularVelocity w_ff "Speed feedforward";
  output Units.AngularVelocity w_cmd "Speed setpoint for the velocity loop (unlimited)";
equation
  w_cmd = K_p*(phi_ref - phi_meas) + w_ff;
end PositionLoop;
