# Pipeline-level choices only; every stage setting lives in conf/.
# The dataset that `dvc repro` runs on: data/raw/<dataset>/ (see README,
# "Your own recordings"). `dvc exp run -S dataset=<name>` overrides it for one run.
dataset: synthetic
