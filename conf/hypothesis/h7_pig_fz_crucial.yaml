# H7 (Sec 7-4, 8-3): H3 on the pig jaw, with goals like the demonstrations' (the bone limits lingual excursions).
name: h7_pig_fz_crucial
statement: On the pig jaw too, F_z is crucial for loosening the tooth.
section: 7-4, 8-3
factor: policy.fz_mode periodic -> none, on the pig jaw
arms:
  - name: with_fz
    policy: {jaw: pig, lingual_goal_rad: 0.35, buccal_goal_rad: 0.3, max_primitives: 24}
  - name: without_fz
    policy: {jaw: pig, lingual_goal_rad: 0.35, buccal_goal_rad: 0.3, max_primitives: 24, fz_mode: none}
criterion:
  measure: loosened
prediction: below
paired: true
min_effect: 0.25
trials: 20
depends_on:
  - "rig: fz_damage_effect, damage_rate (pig)"
thesis:
  result: not tested; Sec 7-4 and 8-3 ask for the hypotheses to be tested on pig jaws
  verdict: ""
