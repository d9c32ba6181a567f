# H3 (Sec 3-2, 7-3, 8-2-2): F_z is crucial for loosening (with vs without F_z control).
name: h3_fz_crucial
statement: The vertical force F_z is crucial for loosening the tooth.
section: 3-2, 7-3, 8-2-2
factor: policy.fz_mode periodic -> none (the large goals of the working policy)
arms:
  - name: with_fz
    policy: {}
  - name: without_fz
    policy: {fz_mode: none}
criterion:
  measure: loosened
prediction: below             # without F_z loosens less often than with F_z
paired: true                  # the same tooth under both arms
min_effect: 0.25
trials: 20
depends_on:
  - "rig: fz_damage_effect (how much F_z speeds up the tearing of the fibres)"
  - "loosened = slope ratio <= fce.loose_slope_ratio = rig.loose_slope_fraction (0.35)"
thesis:
  result: with F_z 9 of 10 loosened (initial runs); without F_z and large goals 0 of 5
  verdict: supported
  counts: [[9, 10], [0, 5]]     # per arm [met, trials], Sec 8-2-3
