within COCrIP;
package Units "SI types of the package (named and defined as in Modelica.Units.SI) and the constant pi"
  constant Real pi = 3.141592653589793 "Ratio of a circle's circumference to its diameter";
  type Angle = Real(final quantity = "Angle", final unit = "rad", displayUnit = "deg");
  type AngularVelocity = Real(final quantity = "AngularVelocity", final unit = "rad/s");
  type Torque = Real(final quantity = "Torque", final unit = "N.m");
  type Inertia = Real(final quantity = "MomentOfInertia", final unit = "kg.m2");
  type RotationalSpringConstant = Real(final quantity = "RotationalSpringConstant", final unit = "N.m/rad");
  type RotationalDampingConstant = Real(final quantity = "RotationalDampingConstant", final unit = "N.m.s/rad");
  type Current = Real(final quantity = "ElectricCurrent", final unit = "A");
  type Voltage = Real(final quantity = "ElectricPotential", final unit = "V");
  type Resistance = Real(final quantity = "Resistance", final unit = "Ohm");
  type Inductance = Real(final quantity = "Inductance", final unit = "H");
  type ElectricalTorqueConstant = Real(final quantity = "ElectricalTorqueConstant", final unit = "N.m/A");
  type Power = Real(final quantity = "Power", final unit = "W");
  type Time = Real(final quantity = "Time", final unit = "s");
  type Length = Real(final quantity = "Length", final unit = "m");
  type Velocity = Real(final quantity = "Velocity", final unit = "m/s");
  annotation(Documentation(info="<html>
<p>Controller gains and other quantities without a Modelica.Units.SI type keep
<code>Real(unit=...)</code>.</p>
</html>"));
end Units;
