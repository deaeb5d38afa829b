within COCrIP.Drives;
block CurrentLoop "PI current loop with pole-zero cancellation, supply-voltage saturation and back-calculation anti-windup"
  parameter Real R(unit="Ohm", min = 1e-60) = 2.0 "Armature resistance the loop is tuned for";
  parameter Real L(unit="H", min = 1e-60) = 1.0e-3 "Armature inductance the loop is tuned for";
  parameter Real w_c(unit="rad/s", min = 1e-60) = 6283.185307179586 "Closed-loop bandwidth (1 kHz)";
  parameter Real V_max(unit="V", min = 1e-60) = 12 "Supply voltage = voltage limit of the H-bridge";
  parameter Real K_p(unit="V/A", min = 1e-60) = L*w_c "Proportional gain (zero at R/L cancels the armature pole)";
  parameter Real K_i(unit="V/(A.s)", min = 0) = R*w_c "Integral gain";
  parameter Real T_t(unit="s", min = 1e-60) = L/R "Back-calculation time constant of the anti-windup";
  input Real i_ref(unit="A") "Current setpoint";
  input Real i_meas(unit="A") "Measured motor current";
  output Real v(unit="V") "Terminal voltage command, limited to +-V_max";
  Real v_unlim(unit="V") "Unlimited PI output";
  Real x(unit="V", start = 0, fixed = true) "Integrator state";
  Real e(unit="A") "Current error";
equation
  e = i_ref - i_meas;
  v_unlim = K_p*e + x;
  v = min(max(v_unlim, -V_max), V_max);
  // Back-calculation: while saturated the integrator is pulled towards the limit.
  der(x) = K_i*e + (v - v_unlim)/T_t;
end CurrentLoop;
