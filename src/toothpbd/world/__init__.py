"""The simulated stand-in for the lab: the rig, the human demonstrator, the recorder, the robot.

``rig`` (jaw, tooth, sensor: the ground truth), ``demonstrator`` (a dentist
who feels the tooth), ``recorder`` (raw recordings and their truth sidecar),
``robot`` (the FCE's robot protocol and its simulated backend), ``kinematic``
(a fully known fixture). The method (``data``, ``analysis``, ``learning``,
``simulation``) never imports this package; an import-linter contract says so.
"""
