package TestModels "Small models that exercise the FMU compiler's FMI interface"
  model Oscillator "Damped oscillator driven by an input; Boolean/Integer parameters select the gain"
    parameter Real k(unit="N/m") = 40.0 "stiffness";
    parameter Real c(unit="N.s/m") = 0.8 "damping";
    parameter Real m(unit="kg") = 0.5 "mass";
    parameter Real x0(unit="m") = 0.01 "initial position";
    parameter Boolean doubleGain = false "double the input force";
    parameter Integer nGain = 1 "integer gain on the input force";
    parameter Real wn(unit="rad/s") = sqrt(k/m) "natural frequency";
    input Real F(unit="N") "applied force";
    output Real x(unit="m", start = x0, fixed = true) "position";
    output Real a(unit="m/s2") "acceleration";
    Real v(unit="m/s", start = 0, fixed = true) "velocity";
  equation
    der(x) = v;
    m*der(v) = (if doubleGain then 2 else 1)*nGain*F - k*x - c*v;
    a = der(v);
  end Oscillator;

  model Lag "First-order lag written as a user would: a start value on a state that is an output"
    parameter Real T(unit="s", min = 1e-6) = 0.5 "time constant";
    input Real u(start = 1.0, min = -10, max = 10, nominal = 2) "input";
    output Real y(start = 0, min = -5, max = 5, nominal = 3) "lagged input";
  equation
    T*der(y) = u - y;
    annotation(experiment(StartTime = 0, StopTime = 2.5, Interval = 0.01, Tolerance = 1e-6));
  end Lag;
end TestModels;
