"""Rollouts per skill, their metrics against the prior's labelled modes, and plots."""
