within COCrIP.Drives;
block TorqueLoop "SEA torque loop on the measured spring torque: feedforward + PI + deflection-rate damping, current limit, clamping anti-windup"
  parameter Units.ElectricalTorqueConstant k_tau(min = 1e-60) = 1.0 "Output torque per ampere (k_t*ratio)";
  parameter Real K_p(unit="1", min = 1e-60) = 8 "Proportional gain on the spring-torque error";
  parameter Real K_i(unit="1/s", min = 0) = 150 "Integral gain on the spring-torque error";
  parameter Units.RotationalDampingConstant B(min = 0) = 0.5 "Damping on the spring deflection rate (damps the SEA resonance)";
  parameter Units.Current i_lim(min = 1e-60) = 1.0 "Current limit (= torque limit / k_tau)";
  parameter Units.Time T_t(min = 1e-60) = 0.02 "Time constant of the anti-windup's stop";
  input Units.Torque tau_ref "Spring torque setpoint";
  input Units.Torque tau_meas "Measured spring torque (deflection times stiffness)";
  input Units.AngularVelocity w_defl "Measured spring deflection rate";
  output Units.Current i_ref "Current reference, limited to +-i_lim";
  Units.Current i_unlim "Unlimited current command";
  Units.Torque tau_cmd "Motor-side torque command referred to the output";
  Units.Torque x(start = 0, fixed = true) "Integrator state";
  Units.Torque e "Spring torque error";
equation
  e = tau_ref - tau_meas;
  tau_cmd = tau_ref + K_p*e + x - B*w_defl;
  i_unlim = tau_cmd/k_tau;
  i_ref = min(max(i_unlim, -i_lim), i_lim);
  der(x) = clampedRate(K_i*e, k_tau*i_unlim, k_tau*i_ref, T_t);
end TorqueLoop;
