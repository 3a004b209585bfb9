"""Preview windows that change from step to step: fixed, adaptive and learned policies."""

from mintorque.preview.policy import (
    ADAPTIVE,
    FEATURES,
    WindowPolicy,
    adaptive_rule,
    learned,
    load_policy,
    named_policy,
)

__all__ = ["ADAPTIVE", "FEATURES", "WindowPolicy", "adaptive_rule", "learned", "load_policy", "named_policy"]
