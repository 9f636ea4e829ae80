# NAVSIM's blind baseline: the 8-value ego status only (no camera), MLP 8 -> 512 -> 512 -> 512 -> 24.
name: ego-status-mlp
architecture: ego_status_mlp
ego_mlp_hidden: 512
