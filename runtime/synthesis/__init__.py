"""Synthesis: SSCA, the symbolic safety constraint adaptation (`ssca`): from samples of a novel
mode to a verified new rule.
"""
