within COCrIP.Examples;
model DriveStall "DriveMotor commanded to 20 rad/s with the sprocket locked by a stiff spring: torque saturates, tau_load = tau_out -> tau_max, i -> i_max, saturated -> 1"
  parameter Units.AngularVelocity w_set = 20 "Speed setpoint";
  parameter Units.RotationalSpringConstant c_lock = 100 "Stiffness of the sprocket lock";
  parameter Units.RotationalDampingConstant d_lock = 2 "Damping of the sprocket lock";
  Actuators.DriveMotor drive "Track drive";
  Units.Angle phi_lock(start = 0, fixed = true) "Sprocket angle in the lock";
  output Units.Torque tau_lock "Torque in the lock (= load torque)";
  output Units.Torque tau_out "Drive torque";
  output Real saturated(unit="1") "Saturation indicator";
  output Units.Current i "Motor current";
equation
  der(phi_lock) = drive.w_out;
  tau_lock = c_lock*phi_lock + d_lock*drive.w_out;
  drive.tau_load = tau_lock;
  drive.w_ref = w_set;
  tau_out = drive.tau_out;
  saturated = drive.saturated;
  i = drive.i;
end DriveStall;
