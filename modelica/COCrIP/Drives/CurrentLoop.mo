within COCrIP.Drives;
block CurrentLoop "PI current loop with pole-zero cancellation, supply-voltage saturation and clamping anti-windup"
  parameter Units.Resistance R(min = 1e-60) = 2.0 "Armature resistance the loop is tuned for";
  parameter Units.Inductance L(min = 1e-60) = 1.0e-3 "Armature inductance the loop is tuned for";
  parameter Units.AngularVelocity w_c(min = 1e-60) = 2*Units.pi*1000 "Closed-loop bandwidth (1 kHz)";
  parameter Units.Voltage V_max(min = 1e-60) = 12 "Supply voltage = voltage limit of the H-bridge";
  parameter Real K_p(unit="V/A", min = 1e-60) = L*w_c "Proportional gain (zero at R/L cancels the armature pole)";
  parameter Real K_i(unit="V/(A.s)", min = 0) = R*w_c "Integral gain";
  parameter Units.Time T_t(min = 1e-60) = L/R "Time constant of the anti-windup's stop";
  input Units.Current i_ref "Current setpoint";
  input Units.Current i_meas "Measured motor current";
  output Units.Voltage v "Terminal voltage command, limited to +-V_max";
  Units.Voltage v_unlim "Unlimited PI output";
  Units.Voltage x(start = 0, fixed = true) "Integrator state";
  Units.Current e "Current error";
equation
  e = i_ref - i_meas;
  v_unlim = K_p*e + x;
  v = min(max(v_unlim, -V_max), V_max);
  der(x) = clampedRate(K_i*e, v_unlim, v, T_t);
end CurrentLoop;
