# H1b (Sec 7-3): the plastic jaw behaves as two buccal sides (no lingual bone).
name: h1b_two_buccal_sides
statement: The plastic jaw has two buccal sides; its lingual and buccal reactions match.
section: 7-3, 8-2-1
factor: none (the working policy against a reference rate)
arms:
  - name: working
    policy: {}
criterion:
  measure: side_asymmetry     # |ln| lingual / buccal stiffest slope (docs/fce.md)
  op: "<="
  threshold: 0.693            # within a factor 2 (a pig jaw's bone makes it 3-4)
prediction: above
p0: 0.5
trials: 20
depends_on:
  - "rig: plastic_bone_stiffness_Nm_per_rad (0: plastic jaws have no bone)"
  - "both sides of the plastic jaw are sampled from the same `plastic` side"
thesis:
  result: the slope decreases over primitives; the contour differs from the pig jaw's
  verdict: supported
