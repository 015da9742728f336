"""The contestants: passive NES designs (the paper's and the optimized ones), classical
semi-active laws, the searches that tune them, and the resolver that turns any policy's
name or file into a policy object the evaluation protocol flies."""

from .configs import PASSIVE_CONFIGS, passive_config
from .policies import baseline_names, resolve_policy

__all__ = ["PASSIVE_CONFIGS", "baseline_names", "passive_config", "resolve_policy"]
