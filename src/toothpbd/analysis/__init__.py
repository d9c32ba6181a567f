"""The analysis of Ch 4: from aligned recordings to clean, segmented data.

``frames`` (Eq (4-1)–(4-5), App B), ``preprocess`` (Sec 4-1: resampling, the
filter of Eq (4-7), trimming), ``segment`` (primitives, Alg 1 change points,
cracks; Sec 4-3, 4-4), ``control_vars`` (Sec 4-2, 6-1-2), ``analyse`` (one
demonstration and a dataset, step by step, and scoring against a truth sidecar).
"""
