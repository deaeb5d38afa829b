within COCrIP.Examples;
model DriveStall "DriveMotor commanded to 20 rad/s with the sprocket locked by a stiff spring: torque saturates, tau_load = tau_out -> tau_max, i -> i_max, saturated -> 1"
  parameter Real w_set(unit="rad/s") = 20 "Speed setpoint";
  parameter Real c_lock(unit="N.m/rad") = 100 "Stiffness of the sprocket lock";
  parameter Real d_lock(unit="N.m.s/rad") = 2 "Damping of the sprocket lock";
  Actuators.DriveMotor drive "Track drive";
  Real phi_lock(unit="rad", start = 0, fixed = true) "Sprocket angle in the lock";
  output Real tau_lock(unit="N.m") "Torque in the lock (= load torque)";
  output Real tau_out(unit="N.m") "Drive torque";
  output Real saturated(unit="1") "Saturation indicator";
  output Real i(unit="A") "Motor current";
equation
  der(phi_lock) = drive.w_out;
  tau_lock = c_lock*phi_lock + d_lock*drive.w_out;
  drive.tau_load = tau_lock;
  drive.w_ref = w_set;
  tau_out = drive.tau_out;
  saturated = drive.saturated;
  i = drive.i;
end DriveStall;
