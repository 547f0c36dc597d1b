"""Stable-Baselines3 training for FlexLaunch-v2 (``flexlaunch train``) and policy loading."""
