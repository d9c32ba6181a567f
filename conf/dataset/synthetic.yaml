# Built-in dataset: demonstrations on the ground-truth rig by the human-like
# demonstrator (src/toothpbd/world/rig.py, demonstrator.py, recorder.py), generated
# by the `demonstrate` stage. Pig jaws over several tooth types, plastic jaws.
name: synthetic
generator: rig
leak_free: 1        # the first demonstration has no sideways F_y leak (Fig 3-4)
groups:
  - {jaw: pig, tooth: molar, count: 6}
  - {jaw: pig, tooth: premolar, count: 4}
  - {jaw: pig, tooth: canine, count: 2}
  - {jaw: plastic, tooth: molar, count: 6}
kinematic: null    # the rig generator
