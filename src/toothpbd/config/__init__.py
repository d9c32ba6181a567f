"""The configuration: the schema over every group, and how ``conf/`` is composed.

``toothpbd.config.schema`` is the root schema (:class:`Config`); each group's
dataclass lives beside the code it parameterises. ``toothpbd.config.store``
registers the schema with Hydra and composes ``conf/`` (:func:`load_config`).
"""

from toothpbd.config.schema import Config, check_config
from toothpbd.config.store import (
    CONF_DIR,
    as_config,
    check_selected_yaml,
    load_config,
    register_configs,
    sweep_context,
)

__all__ = ["CONF_DIR", "Config", "as_config", "check_config", "check_selected_yaml",
           "load_config", "register_configs", "sweep_context"]
