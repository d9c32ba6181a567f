# H6 (Sec 7-3, 8-2-2): the large goals [0.7, 0.9] rad damage the gum, the small [0.5, 0.4] do not.
name: h6_large_goals_gum
statement: The large goals of the initial policy damage the gum more often than small goals.
section: 7-3, 8-2-2
factor: policy goals [0.5, 0.4] -> [0.7, 0.9] rad (lingual, buccal)
arms:
  - name: small_goals
    policy: {lingual_goal_rad: 0.5, buccal_goal_rad: 0.4}
  - name: large_goals
    policy: {lingual_goal_rad: 0.7, buccal_goal_rad: 0.9}
criterion:
  measure: gum_damage         # noted by the experimenter
prediction: above
paired: true
min_effect: 0.25
trials: 20
depends_on:
  - "rig: gum_angle_lingual_rad, gum_angle_buccal_rad (and their spread gum_angle_sd_rad)"
thesis:
  result: large goals damaged at least 4 of 10 gums; small goals 0 of 5
  verdict: supported
  counts: [[0, 5], [4, 10]]     # per arm [met, trials], Sec 8-2-3
