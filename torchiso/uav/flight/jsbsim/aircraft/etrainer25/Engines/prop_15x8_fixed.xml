<?xml version="1.0"?>
<!--
  A two-blade fixed-pitch propeller of 15 in (0.381 m) diameter and 8 in pitch (P/D = 0.53), the
  size a 6-7 kg electric airframe of 2.5 m span turns (written for torchiso, MIT licence).

  The coefficients are an analytic fit, not a measurement, with J = V / (n D):
    C_T(J) = 0.100 (1 - (J / 0.65)^1.5)
    C_P(J) = 0.040 (1 + 0.3 (J / 0.65) - 1.15 (J / 0.65)^2)
  Static C_T 0.10 and C_P 0.04, zero thrust near J = 0.65 (about 1.2 P/D) and a peak efficiency
  C_T J / C_P of about 0.7 near J = 0.45 are the typical values of thin-electric propellers of this
  pitch ratio in published wind-tunnel data (UIUC propeller database, Brandt and Selig 2011).
  Beyond J = 0.70 the propeller windmills (C_P < 0) and drags.
  Inertia: a 50 g blade pair, (1/12) m D^2 = 6.0e-4 kg m^2, plus 1e-4 for the motor's rotor.
-->
<propeller name="prop_15x8_fixed">
  <ixx unit="KG*M2"> 7.0e-4 </ixx>
  <diameter unit="IN"> 15 </diameter>
  <numblades> 2 </numblades>
  <gearratio> 1.0 </gearratio>
  <constspeed> 0 </constspeed>
  <table name="C_THRUST" type="internal">
    <tableData>
         0.00   0.10000
         0.05   0.09787
         0.10   0.09397
         0.15   0.08891
         0.20   0.08293
         0.25   0.07615
         0.30   0.06864
         0.35   0.06049
         0.40   0.05173
         0.45   0.04240
         0.50   0.03253
         0.55   0.02217
         0.60   0.01131
         0.65   0.00000
         0.70  -0.01176
         0.75  -0.02394
         0.80  -0.03654
         0.85  -0.04954
         0.90  -0.06293
         0.95  -0.07669
         1.00  -0.09082
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
         0.00   0.04000
         0.05   0.04065
         0.10   0.04076
         0.15   0.04032
         0.20   0.03934
         0.25   0.03781
         0.30   0.03574
         0.35   0.03312
         0.40   0.02996
         0.45   0.02626
         0.50   0.02201
         0.55   0.01722
         0.60   0.01188
         0.65   0.00600
         0.70  -0.00043
         0.75  -0.00740
         0.80  -0.01491
         0.85  -0.02297
         0.90  -0.03157
         0.95  -0.04072
         1.00  -0.05041
    </tableData>
  </table>
</propeller>
