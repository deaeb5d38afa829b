within COCrIP.Interfaces;
connector Pin "Electrical pin"
  Units.Voltage v "Potential at the pin";
  flow Units.Current i "Current flowing into the pin";
end Pin;
