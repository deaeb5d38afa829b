within COCrIP.Components;
model AngleSensor "Ideal absolute angle sensor: integrates the flange speed"
  Interfaces.Flange flange "Measured flange";
  output Units.Angle phi(start = 0, fixed = true) "Flange angle";
equation
  der(phi) = flange.w;
  flange.tau = 0;
end AngleSensor;
