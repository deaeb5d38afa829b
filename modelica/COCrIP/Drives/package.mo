within COCrIP;
package Drives "Continuous servo-drive control loops (current, velocity, torque, position) and the current-controlled gearmotor"
end Drives;
