within COCrIP.Interfaces;
connector Pin "Electrical pin"
  Real v(unit="V") "Potential at the pin";
  flow Real i(unit="A") "Current flowing into the pin";
end Pin;
