within COCrIP.Examples;
model DriveNoLoad "DriveMotor commanded far above its no-load speed, no load: voltage saturates, w_out -> (k_t*V_supply - R_a*tau_coulomb)/(k_t*k_e + R_a*b_rotor)/ratio"
  parameter Units.AngularVelocity w_set = 100 "Speed setpoint (unreachable)";
  Actuators.DriveMotor drive "Track drive";
  output Units.AngularVelocity w_out "Sprocket speed";
  output Units.Current i "Motor current";
equation
  drive.w_ref = w_set;
  drive.tau_load = 0;
  w_out = drive.w_out;
  i = drive.i;
end DriveNoLoad;
