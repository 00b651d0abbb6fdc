# WILD selection (Tosi et al., BMVC 2017): keep the pixels every confidence measure trusts.
# The defaults reproduce the authors' BMVC 2017 program, which made the paper's BM/W proxies.
name: wild  # registered filter
measures: [da, ds, lrc, apkr, dsm, uc, med]  # the authors' set; dsm needs self_cost_min (bm has it)
top: 0.4  # share of the pixels each non-binary measure (da, ds, apkr, dsm) marks, per image
tolerance: 1.0  # LRC and MED tolerance, pixels
med_window: ${oc.select:data.scale.wild_window,11}  # MED window side (odd; the dataset's data.scale.wild_window where it sets one)
da_window: ${oc.select:data.scale.wild_window,11}  # DA window side (odd; the dataset's data.scale.wild_window where it sets one)
ds_window: ${oc.select:data.scale.wild_window,11}  # DS window side (odd; the dataset's data.scale.wild_window where it sets one)
apkr_window: ${oc.select:data.scale.apkr_window,25}  # APKR window side (odd; the dataset's data.scale.apkr_window where it sets one)
apkr_mode: authors  # authors: each window pixel's costs read at the centre pixel's c1 and c2m candidates (the program); own: the box sum of each pixel's own peak ratio (Kim et al.'s average peak ratio)
ties: first  # first: a top share is exactly floor(top * N) + 1 pixels, ties in raster order, and UC keeps the leftmost of tied matches (the program); all: every tied pixel is kept (no raster-order bias)
med_border: replicate  # replicate: MED's median of the 8-bit map with replicated borders (OpenCV's medianBlur, the program); valid: the median of the window's in-image pixels
dsm_index: uchar  # uchar: DSM reads the right view at column (x - d1) mod 256, as the program's 8-bit index does (wrong beyond column 255); exact: at x - d1
lrc_valid: false  # true: LRC also fails where either view's disparity is 0 (revlight's); false: a right 0 confirms a left 1 (the program)
compile: auto  # APKR's window loop by torch.compile: true, false, or auto (images of 2^17 pixels or more); same sums up to float rounding
native: auto  # C kernels (revlight.native) for APKR's scan and window sums on CPU tensors: auto (where a C compiler builds them; compile then plays no part), true, false; the same numbers up to float rounding
