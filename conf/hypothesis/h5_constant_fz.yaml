# H5 (Sec 8-2-2): a constant F_z is effective.
name: h5_constant_fz
statement: A constant F_z loosens the tooth (a simpler policy than the periodic one).
section: 8-2-2
factor: policy.fz_mode periodic -> constant
arms:
  - name: constant_fz
    policy: {fz_mode: constant}   # the working policy's goals, F_z held at fz_constant_N
criterion:
  measure: loosened
prediction: above
p0: 0.5
trials: 20
depends_on:
  - "rig: fz_damage_effect depends on |F_z| only, not on its shape"
  - "loosened = slope ratio <= fce.loose_slope_ratio = rig.loose_slope_fraction (0.35)"
thesis:
  result: 0 of 2 loosened; too few runs to conclude
  verdict: inconclusive
  counts: [[0, 2]]     # per arm [met, trials], Sec 8-2-3
