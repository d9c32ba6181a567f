# A small rig dataset for tests: one pig-jaw and one plastic-jaw demonstration.
name: fixture
generator: rig
leak_free: 1
groups:
  - {jaw: pig, tooth: premolar, count: 1}
  - {jaw: plastic, tooth: molar, count: 1}
kinematic: null    # the rig generator
