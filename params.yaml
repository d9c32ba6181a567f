# Pipeline-level choices only; every stage setting lives in conf/.
# The dataset that `dvc repro` runs on: data/raw/<dataset>/ (see README,
# "Your own recordings"). `dvc exp run -S dataset=<name>` overrides it for one run.
dataset: synthetic
# The hypotheses `dvc repro` tests: one `reproduce@<name>` and one `robustness@<name>` stage per
# conf/hypothesis/<name>.yaml listed here, and the `report` over all of them.
hypotheses:
  - h1_working_policy
  - h1b_two_buccal_sides
  - h2_fy_natural_reaction
  - h3_fz_crucial
  - h4_residual_fz
  - h5_constant_fz
  - h6_large_goals_gum
  - h6b_small_goals_loosen
  - h7_pig_fz_crucial
