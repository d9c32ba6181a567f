# @package hydra
# Where Hydra writes (selected in conf/config.yaml: `override hydra/output: toothpbd`).
# This lives in a group file, not in conf/config.yaml, because `dvc exp run -S`
# rewrites conf/config.yaml through OmegaConf, which cannot resolve ${now:...}.
#
# A single run (every `dvc repro` stage) writes nothing of Hydra's own into the
# repository: it runs in place, without a .hydra/ directory or a log file.
run:
  dir: .
output_subdir: null
job:
  chdir: false
# A sweep (-m) writes each job under its own directory, never over DVC's outputs.
sweep:
  dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
