within COCrIP.Drives;
partial model PartialCurrentControlledGearmotor "DC gearmotor on an averaged H-bridge with the drive's PI current loop; the gearbox output gear.flange_b is left for the actuator"
  parameter Units.Resistance R_a(min = 1e-60) = 2.0 "Armature resistance";
  parameter Units.Inductance L_a(min = 1e-60) = 1.0e-3 "Armature inductance";
  parameter Units.ElectricalTorqueConstant k_t(min = 1e-60) = 0.010 "Motor torque constant";
  parameter Real k_e(unit="V.s/rad", min = 1e-60) = 0.010 "Motor back-EMF constant";
  parameter Units.Inertia J_rotor(min = 1e-60) = 5.0e-7 "Rotor inertia incl. the gearbox input stage";
  parameter Units.Inertia J_load(min = 0) = 0 "Inertia rigidly attached to the gearbox output (reflected to the rotor)";
  parameter Units.RotationalDampingConstant b_rotor(min = 0) = 8.0e-7 "Motor viscous friction";
  parameter Units.Torque tau_coulomb(min = 0) = 1.2e-3 "Motor Coulomb friction torque";
  parameter Units.AngularVelocity w_coulomb(min = 1e-60) = 10.0 "Motor-speed scale of the Coulomb-friction regularisation";
  parameter Real ratio(unit="1", min = 1e-60) = 35 "Gear reduction ratio (motor speed / output speed)";
  parameter Real eta(unit="1", min = 0.5, max = 1) = 0.75 "Gear efficiency while the motor drives (0.5 .. 1)";
  parameter Units.AngularVelocity w_eps_gear(min = 1e-60) = 10.0 "Motor-speed scale of the gear-loss regularisation";
  parameter Units.Voltage V_supply(min = 1e-60) = 12 "Supply voltage (H-bridge voltage limit)";
  parameter Units.AngularVelocity w_cur(min = 1e-60) = 2*Units.pi*1000 "Current-loop bandwidth (1 kHz)";
  parameter Units.Torque tau_max(min = 1e-60) = 1.0 "Torque limit at the gearbox output (ideal-ratio torque k_t*ratio*i)";
  parameter Units.Current i_max(min = 1e-60) = tau_max/(k_t*ratio) "Current limit that realises tau_max";
  parameter Units.Inertia J_out(min = 1e-60) = J_rotor*ratio^2 + J_load "Total inertia referred to the gearbox output";
  Components.DCMotor motor(R = R_a, L = L_a, kt = k_t, ke = k_e, J = J_rotor + J_load/ratio^2,
    b = b_rotor, tau_c = tau_coulomb, w_c = w_coulomb) "Motor";
  Components.SignalVoltage bridge "Averaged H-bridge";
  Components.Ground ground "Electrical ground";
  Components.Gearbox gear(N = ratio, eff = eta, w_eps = w_eps_gear) "Gearbox";
  CurrentLoop curLoop(R = R_a, L = L_a, w_c = w_cur, V_max = V_supply) "PI current loop";
equation
  connect(bridge.p, motor.p);
  connect(bridge.n, motor.n);
  connect(ground.p, bridge.n);
  connect(motor.flange, gear.flange_a);
  bridge.v_cmd = curLoop.v;
  curLoop.i_meas = motor.i;
end PartialCurrentControlledGearmotor;
