within COCrIP.Examples;
model SEAStep "HingeSEA torque step with the hinge held at 0: tau_spring -> tau_set, deflection -> tau_set/c_spring"
  parameter Real tau_set(unit="N.m") = 0.5 "Torque setpoint step at t = 0";
  Actuators.HingeSEA sea "Hinge SEA in torque mode";
  output Real tau_spring(unit="N.m") "Spring torque";
  output Real deflection(unit="rad") "Spring deflection";
  output Real i(unit="A") "Motor current";
equation
  sea.tau_ref = tau_set;
  sea.q_ref = 0;
  sea.q = 0;
  sea.dq = 0;
  tau_spring = sea.tau_spring;
  deflection = sea.deflection;
  i = sea.i;
end SEAStep;
