# Traditional proxies: the matcher group's matcher, then the filter group's filter.
name: traditional   # registered proxy source
matcher: ${matcher} # the matcher (matcher=bm, sgm, ...)
filter: ${filter}   # the confidence filter (filter=wild, lrc, none)
holefill: false     # fill filtered-out pixels from their neighbours (dense proxies)
