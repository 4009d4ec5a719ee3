"""Gymnasium and PettingZoo environments over the magbot_rl simulation core (not built yet)."""
