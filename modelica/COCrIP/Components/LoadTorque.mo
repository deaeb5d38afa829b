within COCrIP.Components;
model LoadTorque "Load torque source: a positive load opposes positive rotation of the connected shaft"
  Interfaces.Flange flange "Loaded flange";
  input Units.Torque tau "Load torque (positive brakes positive rotation)";
equation
  // Torque acting on the connected component is -tau.
  flange.tau = tau;
end LoadTorque;
