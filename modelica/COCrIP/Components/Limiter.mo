within COCrIP.Components;
block Limiter "Continuous saturation y = min(max(u, uMin), uMax)"
  parameter Real uMax(unit="1") = 1 "Upper limit";
  parameter Real uMin(unit="1") = -uMax "Lower limit";
  input Real u(unit="1") "Input";
  output Real y(unit="1") "Limited output";
equation
  y = min(max(u, uMin), uMax);
end Limiter;
