"""Factor-Controlled Experiments (Ch 3, Sec 7-2, 7-3, 8-2): hypotheses, trials, verdicts.

``hypothesis`` (a hypothesis file checked before any trial runs),
``control_node`` (the working policy on a robot), ``trials`` (teeth, robot runs,
raw recordings, their analysis), ``measures`` (per-trial outcomes),
``verdict`` and ``stats`` (which exact test, and the tests), ``experiment``
(one hypothesis end to end), ``sweeps`` (collecting a multirun).
"""
