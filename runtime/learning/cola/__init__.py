"""COLA: the meta-policy, the offline data D_z, the belief over modes and the lookahead optimisation.

Import the submodules directly (`runtime.learning.cola.policy`, `runtime.learning.cola.clo`, ...); this package file
stays empty of heavy imports so that `numerla lint` never pays for torch.
"""
