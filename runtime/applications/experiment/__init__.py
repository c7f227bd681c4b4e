"""The paper's experiment (`numerla reproduce`): RL vs COLA vs NUMERLA on the crosswalk tasks."""
