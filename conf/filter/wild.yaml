# WILD selection (Tosi et al., BMVC 2017): keep the pixels every confidence measure trusts.
name: wild  # registered filter
measures: [da, ds, lrc, apkr, dsm, uc, med]  # the authors' set; dsm needs self_cost_min (bm has it)
top: 0.4  # share of the pixels each non-binary measure (da, ds, apkr, dsm) marks, per image
tolerance: 1.0  # LRC and MED tolerance, pixels
med_window: 11  # MED window side (odd)
da_window: 11  # DA window side (odd)
ds_window: 11  # DS window side (odd)
apkr_window: 25  # APKR window side (odd)
