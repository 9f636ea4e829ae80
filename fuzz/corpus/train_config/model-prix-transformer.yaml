# PRIX-t: transformer planner, 8 pose queries vs ego/agent queries and the pooled grid.
name: prix-transformer
planner: transformer
