within COCrIP.Examples;
model SEAFree "Free SEA oscillation, hinge held, current kept at zero by back-EMF compensation: deflection = damped cosine at sqrt(c/J_out), J_out = J*N^2"
  parameter Real N_gear(unit="1") = 100 "Gear ratio (as HingeSEA)";
  parameter Units.Inertia J_motor = 5.0e-7 "Rotor inertia (as HingeSEA)";
  parameter Units.RotationalSpringConstant c_spring = 6.0 "Series spring stiffness (as HingeSEA)";
  parameter Units.RotationalDampingConstant d_spring = 0.02 "Series spring damping (as HingeSEA)";
  Components.DCMotor motor(J = J_motor, b = 0, tau_c = 0) "Frictionless motor";
  Components.SignalVoltage source "Voltage source";
  Components.Ground ground "Ground";
  Components.Gearbox gear(N = N_gear, eff = 1) "Lossless gearbox";
  Components.SeriesSpring spring(c = c_spring, d = d_spring, phi_a(start = 0.05)) "Series springs, initial deflection 0.05 rad";
  output Units.Angle deflection "Spring deflection";
  output Units.Torque tau_spring "Spring torque";
equation
  connect(source.p, motor.p);
  connect(source.n, motor.n);
  connect(ground.p, source.n);
  connect(motor.flange, gear.flange_a);
  connect(gear.flange_b, spring.flange_a);
  // Applying exactly the back-EMF keeps L*di/dt = -R*i, so i stays 0: a purely mechanical oscillator.
  source.v_cmd = motor.ke*motor.w;
  spring.phi_b = 0;
  spring.w_b = 0;
  deflection = spring.phi_rel;
  tau_spring = spring.tau;
end SEAFree;
