# Left-right consistency check: keep x when |d_L(x) - d_R(x - d_L(x))| <= tolerance.
name: lrc  # registered filter
tolerance: 1.0  # largest accepted left-right difference, pixels (the paper's 1)
