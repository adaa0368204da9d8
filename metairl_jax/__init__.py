"""metairl-jax: meta inverse reinforcement learning, vmapped over tasks and seeds."""

__version__ = "0.1.0"
