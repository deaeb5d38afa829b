package COCrIP "Actuator models of the COCrIP compliant OmniCrawler in-pipe climbing robot"
  annotation(Documentation(info="<html>
<p>Drive, hinge series elastic actuator and roll actuator of one COCrIP module, written
so that every class flattens to a small explicit ODE without index reduction and
without nonlinear algebraic loops:</p>
<ul>
<li>Rotational flanges carry speed w and torque tau (not angle), so no component
differentiates an angle; angles are integrated only where a class needs them.</li>
<li>Only components with an own state (rotor inertia, inductance, spring deflection,
controller integrators, angle sensors) contain der().</li>
<li>Saturations are continuous (min/max), Coulomb-type friction and gear losses are
regularised with tanh, so there are no events.</li>
</ul>
<p>Units are SI; degrees appear only in descriptions.</p>
</html>"));
end COCrIP;
