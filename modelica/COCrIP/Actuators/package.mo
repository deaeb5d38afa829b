within COCrIP;
package Actuators "Top-level actuator models (FMU classes); their inputs and outputs are the FMU interface"
end Actuators;
