within COCrIP.Components;
model SignalVoltage "Averaged H-bridge: terminal voltage equal to the command (PWM ripple neglected)"
  extends Interfaces.PartialTwoPin;
  input Units.Voltage v_cmd "Commanded terminal voltage (already limited to the supply)";
equation
  v = v_cmd;
end SignalVoltage;
