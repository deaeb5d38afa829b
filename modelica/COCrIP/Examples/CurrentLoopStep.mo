within COCrIP.Examples;
model CurrentLoopStep "Current-loop step on a quasi-locked rotor (huge inertia, no back-EMF): i = i_step*(1 - exp(-w_cur*t)) by pole-zero cancellation"
  extends Drives.PartialCurrentControlledGearmotor(J_rotor = 1.0);
  parameter Units.Current i_step = 1.0 "Current setpoint step at t = 0";
  output Units.Current i "Motor current";
  output Units.Voltage v "Terminal voltage";
equation
  curLoop.i_ref = i_step;
  i = motor.i;
  v = curLoop.v;
end CurrentLoopStep;
