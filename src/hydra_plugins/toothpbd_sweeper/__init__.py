"""The sweeper of ``-m`` runs (``hydra/sweeper: toothpbd`` in conf/config.yaml)."""
