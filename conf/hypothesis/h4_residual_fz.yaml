# H4 (Sec 7-3, 8-2-2): without F_z control the residual F_z stays below a threshold,
# i.e. the F_z of the demonstrations is the dentist's policy, not a reaction.
name: h4_residual_fz
statement: Without F_z control the measured F_z stays small (the demonstrated F_z is pure policy).
section: 7-3, 8-2-2
factor: policy.fz_mode none (small goals, as in Fig 8-7)
arms:
  - name: without_fz
    policy: {lingual_goal_rad: 0.5, buccal_goal_rad: 0.4, fz_mode: none}
criterion:
  measure: fz_residual_N      # 95th percentile of |F_z| while rocking
  op: "<"
  threshold: 3.0
prediction: above
p0: 0.5
trials: 20
depends_on:
  - "rig: rocking_fz_N_per_Nm (the vertical reaction of the socket to rocking)"
  - "the 3 N threshold on the 95th percentile of |F_z|"
thesis:
  result: F_z oscillates with a relatively high magnitude without F_z control (Fig 8-7)
  verdict: not supported
