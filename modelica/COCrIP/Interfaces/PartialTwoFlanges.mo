within COCrIP.Interfaces;
partial model PartialTwoFlanges "Component with a driving-side flange_a and a driven-side flange_b"
  Flange flange_a "Driving side (towards the motor)";
  Flange flange_b "Driven side (towards the load)";
end PartialTwoFlanges;
