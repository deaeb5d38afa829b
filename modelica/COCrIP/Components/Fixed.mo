within COCrIP.Components;
model Fixed "Flange at rest (housing)"
  Interfaces.Flange flange "Fixed flange";
equation
  flange.w = 0;
end Fixed;
