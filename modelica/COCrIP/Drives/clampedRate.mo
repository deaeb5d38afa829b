within COCrIP.Drives;
function clampedRate "Rate of a loop's integrator with clamping anti-windup: the integrand, slowed to a stop (never reversed) while the output is beyond its limit"
  input Real u "Integrand: integral gain times the error";
  input Real y_unlim "Unlimited loop output";
  input Real y "Loop output after its limit";
  input Real T_t(min = 1e-60) "Time constant of the stop: the integrator halts once y_unlim exceeds the limit by u*T_t";
  output Real rate "Integrator rate, between 0 and u";
algorithm
  // Back-calculation (u + (y - y_unlim)/T_t) pulls the integrator back until it cancels the
  // proportional excess, which then outlives the saturation with the wrong sign, and with
  // K_i = 0 nothing ever brings it back. A drive's firmware stops the integrator instead: the
  // correction is clipped to the integrand, so the rate lies between 0 and u. It is continuous
  // (no event), and u itself while the output is within its limit (then y = y_unlim exactly,
  // and the rate's derivatives are those of u: the loop linearizes as the plain PI it is).
  rate := if y_unlim > y or y_unlim < y then u - min(max((y_unlim - y)/T_t, min(u, 0)), max(u, 0)) else u;
end clampedRate;
