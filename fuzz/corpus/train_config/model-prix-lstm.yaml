# PRIX-ls: 2-layer LSTM planner over the 8 poses.
name: prix-lstm
planner: lstm
