within COCrIP.Examples;
model DCMotorStall "Gearmotor on constant voltage with the output locked by a stiff spring: tau_lock -> N*kt*V/R (no speed, so no friction or gear loss)"
  parameter Units.Voltage V = 12 "Constant terminal voltage";
  parameter Real N_gear(unit="1") = 35 "Gear ratio";
  parameter Units.RotationalSpringConstant c_lock = 100 "Stiffness of the output lock";
  parameter Units.RotationalDampingConstant d_lock = 2 "Damping of the output lock";
  Components.DCMotor motor "Motor with default parameters";
  Components.SignalVoltage source "Voltage source";
  Components.Ground ground "Ground";
  Components.Gearbox gear(N = N_gear) "Gearbox";
  Components.SpringDamper lock(c = c_lock, d = d_lock) "Stiff lock of the output";
  Components.Fixed housing "Housing";
  output Units.Torque tau_lock "Torque in the lock";
  output Units.Current i "Motor current";
equation
  connect(source.p, motor.p);
  connect(source.n, motor.n);
  connect(ground.p, source.n);
  connect(motor.flange, gear.flange_a);
  connect(gear.flange_b, lock.flange_a);
  connect(lock.flange_b, housing.flange);
  source.v_cmd = V;
  tau_lock = -lock.tau;
  i = motor.i;
end DCMotorStall;
