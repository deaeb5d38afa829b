within COCrIP.Examples;
model SEAEndStop "Position setpoint beyond the 35 deg stop: q -> (K_p_pos*q_set + c_stop*q_max)/(K_p_pos + c_stop)"
  extends SEAPositionStep(q_set = 1.0);
end SEAEndStop;
