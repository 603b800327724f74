<?xml version="1.0"?>
<!--
  A brushless outrunner limited to 600 W of shaft power (about 750 W electric at 80 % motor
  efficiency, a 5S battery at 20 A), the power class of electric trainers of 6-7 kg (about
  90 W/kg). JSBSim's electric engine gives shaft power = throttle x rated power at every speed;
  written for torchiso, MIT licence.
-->
<electric_engine name="motor_600W">
  <power unit="WATTS"> 600.0 </power>
</electric_engine>
