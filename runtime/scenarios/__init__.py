"""The scenarios the agents drive in: the crosswalk on highway-env (`crosswalk`, `numerla/Crosswalk-v0`)
and on Eclipse SUMO (`sumo_crosswalk`, `numerla/SumoCrosswalk-v0`), and the table of simulators
(`envs`). A new scenario is a new package here.
"""
