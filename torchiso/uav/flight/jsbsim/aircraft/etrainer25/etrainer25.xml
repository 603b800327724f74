<?xml version="1.0"?>
<!--
  etrainer25: a small electric fixed-wing UAV of 2.5 m span for torchiso's JSBSim cross-check.
  Written for torchiso (MIT licence) from first principles; no other aircraft file was copied.
  Where each number comes from: README.md beside this file.
-->
<fdm_config name="etrainer25" version="2.0" release="ALPHA">
  <fileheader>
    <author>torchiso</author>
    <filecreationdate>2026-12-24</filecreationdate>
    <description>Electric high-wing UAV, 6.6 kg, 0.98 m2, 2.5 m span, stall about 9 m/s.</description>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.98 </wingarea>
    <wingspan unit="M"> 2.50 </wingspan>
    <chord unit="M"> 0.392 </chord>
    <htailarea unit="M2"> 0.17 </htailarea>
    <htailarm unit="M"> 1.10 </htailarm>
    <vtailarea unit="M2"> 0.08 </vtailarea>
    <vtailarm unit="M"> 1.10 </vtailarm>
    <!-- the moment coefficients below are about the centre of gravity: AERORP is put there -->
    <location name="AERORP" unit="M"> <x> 0.40 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.20 </x> <y> 0 </y> <z> 0.05 </z> </location>
    <location name="VRP" unit="M"> <x> 0.40 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2"> 0.64 </ixx>
    <iyy unit="KG*M2"> 0.77 </iyy>
    <izz unit="KG*M2"> 1.16 </izz>
    <ixz unit="KG*M2"> 0.0 </ixz>
    <emptywt unit="KG"> 6.6 </emptywt>
    <location name="CG" unit="M"> <x> 0.40 </x> <y> 0 </y> <z> 0 </z> </location>
  </mass_balance>

  <ground_reactions>
    <!-- skids, so that a descent into the ground ends on them rather than through them -->
    <contact type="BOGEY" name="NOSE">
      <location unit="M"> <x> 0.10 </x> <y> 0 </y> <z> -0.20 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.05 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 150 </spring_coeff> <damping_coeff unit="LBS/FT/SEC"> 15 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer> <brake_group> NONE </brake_group> <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_MAIN">
      <location unit="M"> <x> 0.50 </x> <y> -0.20 </y> <z> -0.20 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.05 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 150 </spring_coeff> <damping_coeff unit="LBS/FT/SEC"> 15 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer> <brake_group> NONE </brake_group> <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_MAIN">
      <location unit="M"> <x> 0.50 </x> <y> 0.20 </y> <z> -0.20 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.05 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 150 </spring_coeff> <damping_coeff unit="LBS/FT/SEC"> 15 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer> <brake_group> NONE </brake_group> <retractable> 0 </retractable>
    </contact>
  </ground_reactions>

  <propulsion>
    <engine file="motor_600W">
      <thruster file="prop_15x8_fixed">
        <location unit="M"> <x> -0.05 </x> <y> 0 </y> <z> 0 </z> </location>
        <orient unit="DEG"> <pitch> 0 </pitch> <roll> 0 </roll> <yaw> 0 </yaw> </orient>
        <sense> 1 </sense>
      </thruster>
    </engine>
  </propulsion>

  <!-- Commands in [-1, 1]: positive elevator = trailing edge down (nose down), positive aileron
       = right wing down, positive rudder = nose left, as JSBSim's shipped aircraft. -->
  <flight_control name="etrainer25">
    <channel name="Pitch">
      <summer name="fcs/pitch-sum">
        <input> fcs/elevator-cmd-norm </input> <input> fcs/pitch-trim-cmd-norm </input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/elevator-control">
        <input> fcs/pitch-sum </input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output> fcs/elevator-pos-rad </output>
      </aerosurface_scale>
    </channel>
    <channel name="Roll">
      <summer name="fcs/roll-sum">
        <input> fcs/aileron-cmd-norm </input> <input> fcs/roll-trim-cmd-norm </input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/aileron-control">
        <input> fcs/roll-sum </input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output> fcs/left-aileron-pos-rad </output>
      </aerosurface_scale>
    </channel>
    <channel name="Yaw">
      <summer name="fcs/yaw-sum">
        <input> fcs/rudder-cmd-norm </input> <input> fcs/yaw-trim-cmd-norm </input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/rudder-control">
        <input> fcs/yaw-sum </input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output> fcs/rudder-pos-rad </output>
      </aerosurface_scale>
    </channel>
  </flight_control>

  <aerodynamics>
    <axis name="LIFT">
      <function name="aero/force/lift_alpha">
        <description>Lift with alpha: CL0 0.25, slope 4.8 /rad, CLmax 1.30 at 12.6 deg, stall break</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
              -0.30  -0.60
              -0.20  -0.71
               0.00   0.25
               0.20   1.21
               0.22   1.30
               0.25   1.24
               0.30   1.05
               0.40   0.95
               0.60   0.85
               1.00   0.50
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/lift_q">
        <description>Lift with pitch rate: CLq 6.0 (tail lift of the pitching motion)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <property>velocities/q-aero-rad_sec</property> <property>aero/ci2vel</property>
          <value> 6.0 </value>
        </product>
      </function>
      <function name="aero/force/lift_elevator">
        <description>Lift with elevator: CL_de 0.35 /rad</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <value> 0.35 </value>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/drag_basic">
        <description>Parasite drag CD0 0.030 (wing, fuselage, skids, tail), more past the stall</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
              -0.30  0.120
              -0.15  0.040
               0.00  0.030
               0.22  0.040
               0.30  0.120
               0.60  0.600
               1.00  1.100
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/drag_induced">
        <description>Induced drag k CL^2, k = 1 / (pi e A), A 6.38, e 0.80</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <property>aero/cl-squared</property>
          <value> 0.0624 </value>
        </product>
      </function>
      <function name="aero/force/drag_beta">
        <description>Drag with sideslip</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <abs><property>aero/beta-rad</property></abs>
          <value> 0.15 </value>
        </product>
      </function>
      <function name="aero/force/drag_elevator">
        <description>Drag with elevator deflection</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <abs><property>fcs/elevator-pos-rad</property></abs>
          <value> 0.02 </value>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/side_beta">
        <description>Side force with sideslip: CYb -0.35 /rad (fuselage and fin)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <value> -0.35 </value>
        </product>
      </function>
      <function name="aero/force/side_rudder">
        <description>Side force with rudder: CY_dr 0.12 /rad</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> 0.12 </value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/roll_beta">
        <description>Dihedral effect: Clb -0.07 /rad</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value> -0.07 </value>
        </product>
      </function>
      <function name="aero/moment/roll_p">
        <description>Roll damping: Clp -0.45 (strip theory, slope 4.8, taper 1)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property>
          <value> -0.45 </value>
        </product>
      </function>
      <function name="aero/moment/roll_r">
        <description>Roll with yaw rate: Clr 0.12 at cruise lift</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property>
          <value> 0.12 </value>
        </product>
      </function>
      <function name="aero/moment/roll_aileron">
        <description>Aileron power: Cl_da 0.15 /rad (ailerons of 40 % of the semi-span)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value> 0.15 </value>
        </product>
      </function>
      <function name="aero/moment/roll_rudder">
        <description>Roll with rudder: Cl_dr 0.005 /rad</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> 0.005 </value>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/pitch_basic">
        <description>Cm0 0.03 and Cma -0.60 /rad (static margin 12.5 % of chord)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
          <sum>
            <value> 0.03 </value>
            <product> <value> -0.60 </value> <property>aero/alpha-rad</property> </product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/pitch_q">
        <description>Pitch damping: Cmq -12 (tail volume 0.49, tail arm 2.8 chords)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property>
          <value> -12.0 </value>
        </product>
      </function>
      <function name="aero/moment/pitch_alphadot">
        <description>Downwash lag: Cmadot -4</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property> <property>aero/alphadot-rad_sec</property>
          <value> -4.0 </value>
        </product>
      </function>
      <function name="aero/moment/pitch_elevator">
        <description>Elevator power: Cm_de -1.0 /rad (tail slope 4, volume 0.49, tau 0.5)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property>
          <value> -1.0 </value>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/yaw_beta">
        <description>Weathercock stability: Cnb 0.07 /rad</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value> 0.07 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_r">
        <description>Yaw damping: Cnr -0.10</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property>
          <value> -0.10 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_p">
        <description>Yaw with roll rate: Cnp -0.06 (about -CL / 8)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property>
          <value> -0.06 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_aileron">
        <description>Adverse yaw: Cn_da -0.01 /rad</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value> -0.01 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_rudder">
        <description>Rudder power: Cn_dr -0.06 /rad (positive rudder, nose left)</description>
        <product>
          <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> -0.06 </value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
