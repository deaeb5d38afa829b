within COCrIP.Drives;
block TorqueLoop "SEA torque loop on the measured spring torque: feedforward + PI + deflection-rate damping, current limit, anti-windup"
  parameter Real k_tau(unit="N.m/A", min = 1e-60) = 1.0 "Output torque per ampere (k_t*ratio)";
  parameter Real K_p(unit="1", min = 1e-60) = 8 "Proportional gain on the spring-torque error";
  parameter Real K_i(unit="1/s", min = 0) = 150 "Integral gain on the spring-torque error";
  parameter Real B(unit="N.m.s/rad", min = 0) = 0.5 "Damping on the spring deflection rate (damps the SEA resonance)";
  parameter Real i_lim(unit="A", min = 1e-60) = 1.0 "Current limit (= torque limit / k_tau)";
  parameter Real T_t(unit="s", min = 1e-60) = 0.02 "Back-calculation time constant of the anti-windup";
  input Real tau_ref(unit="N.m") "Spring torque setpoint";
  input Real tau_meas(unit="N.m") "Measured spring torque (deflection times stiffness)";
  input Real w_defl(unit="rad/s") "Measured spring deflection rate";
  output Real i_ref(unit="A") "Current reference, limited to +-i_lim";
  Real i_unlim(unit="A") "Unlimited current command";
  Real tau_cmd(unit="N.m") "Motor-side torque command referred to the output";
  Real x(unit="N.m", start = 0, fixed = true) "Integrator state";
  Real e(unit="N.m") "Spring torque error";
equation
  e = tau_ref - tau_meas;
  tau_cmd = tau_ref + K_p*e + x - B*w_defl;
  i_unlim = tau_cmd/k_tau;
  i_ref = min(max(i_unlim, -i_lim), i_lim);
  der(x) = K_i*e + k_tau*(i_ref - i_unlim)/T_t;
end TorqueLoop;
