within COCrIP.Interfaces;
connector Flange "Rotational flange carrying speed and cut torque (balanced: one potential, one flow variable)"
  Units.AngularVelocity w "Absolute angular speed of the flange";
  flow Units.Torque tau "Cut torque acting on the component through this flange";
  annotation(Documentation(info="<html>
<p>Speed-based instead of angle-based: a spring-damper then integrates its own deflection
and nothing differentiates an angle, which keeps the flattened system index 1.
Sign convention as in the Modelica Standard Library: tau is the torque that acts on the
component owning the flange; connected flanges sum their tau to zero.</p>
</html>"));
end Flange;
