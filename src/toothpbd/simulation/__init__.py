"""The closed-loop simulation of Ch 7-1 on the learned models, batched over trials.

By level: ``decision`` (phases, goals, the detector), ``controller``
(impedance + outer integral controller, Eq (7-1), (7-2)), ``environment`` (the
learned tooth and its switching rules), ``dynamics`` (symplectic Euler); one
struct-of-arrays ``state`` with ``select(mask)``; ``closed_loop`` runs them in
lock-step; ``metrics`` reports; ``stability`` checks the discrete loop.
Never imports the simulated world (:mod:`toothpbd.world`).
"""
