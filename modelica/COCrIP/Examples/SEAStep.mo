within COCrIP.Examples;
model SEAStep "HingeSEA torque step with the hinge held at 0: tau_spring -> tau_set, deflection -> tau_set/c_spring"
  parameter Units.Torque tau_set = 0.5 "Torque setpoint step at t = 0";
  Actuators.HingeSEA sea "Hinge SEA in torque mode";
  output Units.Torque tau_spring "Spring torque";
  output Units.Angle deflection "Spring deflection";
  output Units.Current i "Motor current";
equation
  sea.tau_ref = tau_set;
  sea.q_ref = 0;
  sea.q = 0;
  sea.dq = 0;
  tau_spring = sea.tau_spring;
  deflection = sea.deflection;
  i = sea.i;
end SEAStep;
