# H2 (Sec 3-2, 7-3, 8-2-1): the F_y trend of the demonstrations is a natural reaction to F_z.
name: h2_fy_natural_reaction
statement: The trend of F_y is a natural reaction to the vertical force F_z.
section: 3-2, 7-3, 8-2-1
factor: none (the working policy, whose F_z has a trend, against a reference rate)
arms:
  - name: working
    policy: {}
criterion:
  measure: fy_trend_ratio     # F_y trend per N of F_z trend
  op: ">="
  threshold: 0.3333           # Sec 7-3: at least one third of the F_z trend
prediction: above
p0: 0.5
trials: 20
depends_on:
  - "rig: fz_fy_coupling (the natural F_y per N of F_z)"
  - "fy_trend_ratio: regression of F_y on T_x, |T_x| and the F_z trend (docs/fce.md)"
thesis:
  result: no F_y trend above 10 N, one third of the F_z trend
  verdict: not supported
