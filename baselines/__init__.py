"""Controllers for FlexLaunch-v2 with Stable-Baselines3's ``predict`` interface."""

from baselines.pd import PDController, paper_pd

__all__ = ["PDController", "paper_pd"]
