# H1 (Sec 7-3, 8-2-1): the working policy, run by the robot, loosens the tooth.
name: h1_working_policy
statement: The control policy of Sec 6-3, applied by the robot, loosens the tooth.
section: 7-3, 8-2-1
factor: none (the working policy against a reference rate)
arms:
  - name: working
    policy: {}
criterion:
  measure: loosened           # slope ratio <= fce.loose_slope_ratio (the rig's loose)
prediction: above
p0: 0.5                       # loosens more often than not
trials: 20
depends_on:
  - "loosened = slope ratio <= fce.loose_slope_ratio = rig.loose_slope_fraction (0.35)"
  - "rig: plastic_damage_rate, fz_damage_effect (loosening under F_z)"
thesis:
  result: 9 of 10 initial runs loosened the tooth (5 extracted, 3 loose with incidents)
  verdict: supported
  counts: [[9, 10]]     # per arm [met, trials], Sec 8-2-3
