within COCrIP.Examples;
model DriveSpeedStep "DriveMotor speed step to 20 rad/s (0.5 m/s) under a constant load: w_out -> w_set, k_t*i -> b*w_m + tau_c + tau_L/(ratio*eta)"
  parameter Units.AngularVelocity w_set = 20 "Speed setpoint (0.5 m/s track speed)";
  parameter Units.Torque tau_L = 0.3 "Constant load torque";
  Actuators.DriveMotor drive "Track drive";
  output Units.AngularVelocity w_out "Sprocket speed";
  output Units.Velocity v_track "Track speed";
  output Units.Current i "Motor current";
equation
  drive.w_ref = w_set;
  drive.tau_load = tau_L;
  w_out = drive.w_out;
  v_track = drive.v_track;
  i = drive.i;
end DriveSpeedStep;
