# PRIX-mlp: MLP planner on [ego query | pooled planner grid] (docs/planner-heads.md).
name: prix-mlp
planner: mlp
