within COCrIP.Actuators;
model DriveMotor "Crawler track drive of one side: gearmotor with PI current and PI velocity loops (CiA 402 cyclic synchronous velocity), torque limit 1 N.m at the sprocket"
  extends Drives.PartialCurrentControlledGearmotor(ratio = 35, tau_max = 1.0, J_load = 2.5e-5);
  parameter Units.Length r_sprocket(min = 1e-60) = 0.025 "Sprocket pitch radius (module diameter 50 mm)";
  parameter Units.AngularVelocity w_vel(min = 1e-60) = 2*Units.pi*30 "Velocity-loop crossover (30 Hz)";
  parameter Real K_p_vel(unit="A.s/rad", min = 1e-60) = J_out*w_vel/(k_t*ratio) "Velocity-loop proportional gain (crossover w_vel on the inertia J_out)";
  parameter Real K_i_vel(unit="A/rad", min = 0) = K_p_vel*w_vel/4 "Velocity-loop integral gain (PI zero a factor 4 below crossover)";
  parameter Units.Current i_sat_band(min = 1e-60) = 0.02*i_max "Current excess over the limit at which the saturation indicator reaches tanh(1)";
  input Units.AngularVelocity w_ref "Sprocket speed setpoint (cyclic synchronous velocity)";
  input Units.Torque tau_load "Load torque at the sprocket = traction force * r_sprocket (positive opposes positive rotation)";
  output Units.Torque tau_out "Drive torque at the sprocket k_t*ratio*i (the torque a locked sprocket receives)";
  output Units.AngularVelocity w_out "Sprocket speed";
  output Units.Velocity v_track "Track speed w_out*r_sprocket";
  output Units.Current i "Motor current";
  output Real saturated(unit="1") "Smooth 0..1 indicator that the current (torque) limit is active";
  Drives.VelocityLoop velLoop(K_p = K_p_vel, K_i = K_i_vel, i_lim = i_max) "PI velocity loop with current limit";
  Components.LoadTorque load "Load torque from the contact model";
equation
  connect(gear.flange_b, load.flange);
  load.tau = tau_load;
  velLoop.w_ref = w_ref;
  velLoop.w_meas = gear.flange_b.w;
  curLoop.i_ref = velLoop.i_ref;
  w_out = gear.flange_b.w;
  v_track = w_out*r_sprocket;
  i = motor.i;
  tau_out = k_t*ratio*motor.i;
  // 0 while the limiter passes the PI output unchanged, -> 1 once the request exceeds the limit.
  saturated = tanh(((velLoop.i_unlim - velLoop.i_ref)/i_sat_band)^2);
  annotation(Documentation(info="<html>
<p>Causality: load torque in, speed out. The contact model computes the traction force from
the slip velocity (track speed minus ground speed), so it needs v_track/w_out and returns the
load torque; the drive integrates the speed on its own inertia (rotor reflected through the gear,
plus sprocket and track) so no algebraic loop is formed across the co-simulation interface.</p>
<p>The current limit i_max = tau_max/(k_t*ratio) makes tau_out saturate at tau_max; while the
sprocket moves, it receives tau_out minus motor friction, gear loss and the inertial torque.</p>
</html>"));
end DriveMotor;
