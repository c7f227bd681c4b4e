"""Learning: COLA, the conjectural online lookahead adaptation (`cola`: the meta-policy, D_z, the
belief over modes, CLO), and the driving `agent` with the paper's methods.
"""
