within COCrIP.Drives;
block PositionTorqueLoop "PI position loop with speed damping whose output is a torque setpoint, limited, anti-windup"
  parameter Real K_p(unit="N.m/rad", min = 1e-60) = 2.0 "Stiffness of the position loop";
  parameter Real K_i(unit="N.m/(rad.s)", min = 0) = 0 "Integral gain (0: P loop)";
  parameter Real K_d(unit="N.m.s/rad", min = 0) = 0.05 "Damping on the measured speed";
  parameter Real tau_lim(unit="N.m", min = 1e-60) = 1.0 "Torque setpoint limit";
  parameter Real T_t(unit="s", min = 1e-60) = 0.05 "Back-calculation time constant of the anti-windup";
  input Real q_ref(unit="rad") "Angle setpoint";
  input Real q_meas(unit="rad") "Measured angle";
  input Real w_meas(unit="rad/s") "Measured speed";
  output Real tau(unit="N.m") "Torque setpoint, limited to +-tau_lim";
  Real tau_unlim(unit="N.m") "Unlimited torque setpoint";
  Real x(unit="N.m", start = 0, fixed = true) "Integrator state";
  Real e(unit="rad") "Angle error";
equation
  e = q_ref - q_meas;
  tau_unlim = K_p*e + x - K_d*w_meas;
  tau = min(max(tau_unlim, -tau_lim), tau_lim);
  der(x) = K_i*e + (tau - tau_unlim)/T_t;
end PositionTorqueLoop;
