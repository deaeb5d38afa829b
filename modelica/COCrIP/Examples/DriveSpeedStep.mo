within COCrIP.Examples;
model DriveSpeedStep "DriveMotor speed step to 20 rad/s (0.5 m/s) under a constant load: w_out -> w_set, k_t*i -> b*w_m + tau_c + tau_L/(ratio*eta)"
  parameter Real w_set(unit="rad/s") = 20 "Speed setpoint (0.5 m/s track speed)";
  parameter Real tau_L(unit="N.m") = 0.3 "Constant load torque";
  Actuators.DriveMotor drive "Track drive";
  output Real w_out(unit="rad/s") "Sprocket speed";
  output Real v_track(unit="m/s") "Track speed";
  output Real i(unit="A") "Motor current";
equation
  drive.w_ref = w_set;
  drive.tau_load = tau_L;
  w_out = drive.w_out;
  v_track = drive.v_track;
  i = drive.i;
end DriveSpeedStep;
