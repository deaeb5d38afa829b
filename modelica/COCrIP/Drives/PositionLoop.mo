within COCrIP.Drives;
block PositionLoop "P position loop with speed feedforward (cyclic synchronous position), output is a speed setpoint"
  parameter Real K_p(unit="1/s", min = 1e-60) = 10 "Position gain (speed setpoint per angle error)";
  input Real phi_ref(unit="rad") "Angle setpoint";
  input Real phi_meas(unit="rad") "Measured angle";
  input Real w_ff(unit="rad/s") "Speed feedforward";
  output Real w_cmd(unit="rad/s") "Speed setpoint for the velocity loop (unlimited)";
equation
  w_cmd = K_p*(phi_ref - phi_meas) + w_ff;
end PositionLoop;
