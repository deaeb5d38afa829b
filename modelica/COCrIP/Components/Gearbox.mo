within COCrIP.Components;
model Gearbox "Massless gearbox with continuous load-dependent loss (efficiency while driving, regularised through zero speed)"
  extends Interfaces.PartialTwoFlanges;
  parameter Real N(unit="1", min = 1e-60) = 35 "Reduction ratio w_a/w_b";
  parameter Real eff(unit="1", min = 0.5, max = 1) = 0.75 "Efficiency when flange_a drives flange_b (0.5 .. 1, see info)";
  parameter Units.AngularVelocity w_eps(min = 1e-60) = 10.0 "Flange_a speed scale of the tanh regularisation of the loss";
  Units.Torque tau_loss "Loss torque referred to flange_a (opposes the motion of flange_a)";
  Units.Power P_loss "Dissipated power (>= 0)";
equation
  flange_a.w = N*flange_b.w;
  // Tooth friction proportional to the transmitted torque, directed against the motion.
  // It is computed from the driven-side torque flange_b.tau, which in every COCrIP actuator
  // is known from states or inputs (load torque, spring torque): the equation stays explicit.
  tau_loss = (1/eff - 1)*abs(flange_b.tau)/N*tanh(flange_a.w/w_eps);
  flange_a.tau = -flange_b.tau/N + tau_loss;
  P_loss = tau_loss*flange_a.w;
  annotation(Documentation(info="<html>
<p>Driving (power from a to b, |w_a| much greater than w_eps): |tau_b| = eff*N*|tau_a|.
Back-driven: |tau_a| = (2 - 1/eff)*|tau_b|/N, so eff must exceed 0.5 (with eff below 0.5
a real gear would be self-locking, which this continuous model does not represent).
At zero speed the regularised loss vanishes, so a locked output sees the ideal-ratio torque.</p>
<p>Connect flange_a to an inertia (the motor) and flange_b to an element that determines
its torque (load torque source, spring); the loss is a function of flange_b.tau.</p>
</html>"));
end Gearbox;
