within COCrIP.Drives;
block PositionTorqueLoop "PI position loop with speed damping whose output is a torque setpoint, limited, clamping anti-windup"
  parameter Units.RotationalSpringConstant K_p(min = 1e-60) = 2.0 "Stiffness of the position loop";
  parameter Real K_i(unit="N.m/(rad.s)", min = 0) = 0 "Integral gain (0: P loop)";
  parameter Units.RotationalDampingConstant K_d(min = 0) = 0.05 "Damping on the measured speed";
  parameter Units.Torque tau_lim(min = 1e-60) = 1.0 "Torque setpoint limit";
  parameter Units.Time T_t(min = 1e-60) = 0.05 "Time constant of the anti-windup's stop";
  input Units.Angle q_ref "Angle setpoint";
  input Units.Angle q_meas "Measured angle";
  input Units.AngularVelocity w_meas "Measured speed";
  output Units.Torque tau "Torque setpoint, limited to +-tau_lim";
  Units.Torque tau_unlim "Unlimited torque setpoint";
  Units.Torque x(start = 0, fixed = true) "Integrator state";
  Units.Angle e "Angle error";
equation
  e = q_ref - q_meas;
  tau_unlim = K_p*e + x - K_d*w_meas;
  tau = min(max(tau_unlim, -tau_lim), tau_lim);
  der(x) = clampedRate(K_i*e, tau_unlim, tau, T_t);
end PositionTorqueLoop;
