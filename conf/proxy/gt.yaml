# Ground truth as proxies (upper bounds).
name: gt     # registered proxy source
noc: false   # true: non-occluded ground truth only
