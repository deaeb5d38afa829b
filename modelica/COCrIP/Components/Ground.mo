within COCrIP.Components;
model Ground "Electrical ground (zero potential)"
  Interfaces.Pin p "Grounded pin";
equation
  p.v = 0;
end Ground;
