# H6b (Sec 8-2-2): the small goals [0.5, 0.4] rad still loosen the tooth.
name: h6b_small_goals_loosen
statement: The small goals [0.5, 0.4] rad still loosen the tooth.
section: 8-2-2
factor: policy goals [0.7, 0.9] -> [0.5, 0.4] rad
arms:
  - name: small_goals
    policy: {lingual_goal_rad: 0.5, buccal_goal_rad: 0.4}
criterion:
  measure: loosened
prediction: above
p0: 0.5
trials: 20
depends_on:
  - "rig: plastic_damage_rate and the plastic side's yield angle"
  - "loosened = slope ratio <= fce.loose_slope_ratio = rig.loose_slope_fraction (0.35)"
thesis:
  result: 3 of 5 loosened, gums and roots intact
  verdict: supported
  counts: [[3, 5]]     # per arm [met, trials], Sec 8-2-3
