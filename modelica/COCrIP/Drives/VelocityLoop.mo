within COCrIP.Drives;
block VelocityLoop "PI velocity loop; its current reference is limited to +-i_lim (torque limit), clamping anti-windup"
  parameter Real K_p(unit="A.s/rad", min = 1e-60) = 0.38 "Proportional gain";
  parameter Real K_i(unit="A/rad", min = 0) = 18 "Integral gain";
  parameter Units.Current i_lim(min = 1e-60) = 2.857 "Current limit (= torque limit / (k_t*ratio))";
  parameter Units.Time T_t(min = 1e-60) = K_p/K_i "Time constant of the anti-windup's stop";
  input Units.AngularVelocity w_ref "Speed setpoint";
  input Units.AngularVelocity w_meas "Measured speed";
  output Units.Current i_ref "Current reference for the current loop, limited to +-i_lim";
  Units.Current i_unlim "Unlimited PI output";
  Units.Current x(start = 0, fixed = true) "Integrator state";
  Units.AngularVelocity e "Speed error";
equation
  e = w_ref - w_meas;
  i_unlim = K_p*e + x;
  i_ref = min(max(i_unlim, -i_lim), i_lim);
  der(x) = clampedRate(K_i*e, i_unlim, i_ref, T_t);
end VelocityLoop;
