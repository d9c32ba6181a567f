"""toothpbd: learning control policies for tooth extraction from demonstrations.

From kinesthetic demonstrations recorded on a force/torque-sensed jaw to
learned GMM/GMR models, a closed-loop simulation and Factor-Controlled
Experiments, following Zhang (2016), "Learning Control Policies for Tooth
Extraction", TU Delft.
"""

__version__ = "0.1.0"
