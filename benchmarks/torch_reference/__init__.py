"""The torch reference: gymnasium ports of our envs, demo export, imitation AIRL + SB3 PPO.

Needs the ``bench`` extra (``pip install -e ".[bench]"``); nothing in the core package
imports it.
"""
