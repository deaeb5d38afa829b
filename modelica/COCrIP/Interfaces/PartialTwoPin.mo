within COCrIP.Interfaces;
partial model PartialTwoPin "Electrical two-pin element with voltage v = p.v - n.v and current i into p"
  Pin p "Positive pin";
  Pin n "Negative pin";
  Units.Voltage v "Voltage drop p.v - n.v";
  Units.Current i "Current flowing from p to n";
equation
  v = p.v - n.v;
  0 = p.i + n.i;
  i = p.i;
end PartialTwoPin;
