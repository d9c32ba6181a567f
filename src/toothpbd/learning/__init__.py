"""Learning from the segmented demonstrations (Ch 5–6).

``gmr`` (GMM/GMR, model files without pickle), ``segments`` (primitives as the
learning sees them), ``policy`` (the reproduction policy, Sec 6-2-2, 6-3),
``reaction`` (the tooth reaction model and its switching rules, Sec 5-2),
``detector`` (the ultimate-strength detector, Fig 6-11), ``dmp`` and
``comparison`` (the DMP baseline of Sec 6-2), ``trajectory_metrics`` (LASA).
"""
