/* revlight's native CPU kernels for census block matching and WILD.
 *
 * Each kernel computes, for one image and a range of planes or rows, exactly what the torch
 * code beside it computes (revlight/matching/census.py, base.py, filters/confidence.py), so
 * the Python side can split the work over threads (ctypes releases the GIL during a call).
 * Plain C99, no allocation: every buffer comes from the caller. The loops are written so
 * that the compiler vectorises their inner, contiguous dimension.
 *
 * Layouts: images are H x W row-major; a cost volume is D x H x W (candidate planes).
 */

#include <math.h>
#include <stdint.h>

static inline int32_t popcount32(uint32_t v)
{
    v = v - ((v >> 1) & 0x55555555u);
    v = (v & 0x33333333u) + ((v >> 2) & 0x33333333u);
    v = (v + (v >> 4)) & 0x0F0F0F0Fu;
    return (int32_t)((v * 0x01010101u) >> 24);
}

/* Hamming distances of shift d for one row: left x against right x - d, a right column
 * outside the image being column 0 (the BMVC 2017 program's rule). */
static void row_distances(const int32_t *l, const int32_t *rc, int W, int d, int32_t *out)
{
    int lo = d > 0 ? d : 0;           /* first x with 0 <= x - d */
    int hi = d < 0 ? W + d : W;       /* one past the last x with x - d < W */
    if (lo > W) lo = W;
    if (hi < 0) hi = 0;
    if (hi < lo) hi = lo;
    const uint32_t first = (uint32_t)rc[0];
    for (int x = 0; x < lo; x++) out[x] = popcount32((uint32_t)l[x] ^ first);
    for (int x = lo; x < hi; x++) out[x] = popcount32((uint32_t)l[x] ^ (uint32_t)rc[x - d]);
    for (int x = hi; x < W; x++) out[x] = popcount32((uint32_t)l[x] ^ first);
}

/* Sums of a row over the block-wide windows, cells outside the row counting 0. */
static void row_box(const int32_t *in, int W, int r, int32_t *out)
{
    int a = r < W ? r : W, b = W - r > a ? W - r : a;
    for (int x = 0; x < a; x++) {
        int32_t s = 0;
        for (int k = -r; k <= r; k++) if (x + k >= 0 && x + k < W) s += in[x + k];
        out[x] = s;
    }
    /* One pass per window offset, vectorised along the row. */
    for (int x = a; x < b; x++) out[x] = in[x - r];
    for (int k = -r + 1; k <= r; k++) {
        const int32_t *src = in + k;
        for (int x = a; x < b; x++) out[x] += src[x];
    }
    for (int x = b; x < W; x++) {
        int32_t s = 0;
        for (int k = -r; k <= r; k++) if (x + k >= 0 && x + k < W) s += in[x + k];
        out[x] = s;
    }
}

/* Box sums (in-image cells, zero outside) of the Hamming distances of the shifts d0..d1-1
 * of left codes l against right codes rc, both H x W. ring: a (2r + 1) x W int32 buffer
 * (the row sums of the rows the box spans), acc: 2 x W int32. When out is not NULL, shift
 * d0 + k is written to out + k * H * W as float32 sum * scale (one float32 multiply, as
 * torch's); when best is not NULL, it is lowered to the integer sums where they are
 * smaller. The box slides down the image: each row's sums enter once and leave once. */
void rl_census_box_costs(const int32_t *l, const int32_t *rc, int H, int W, int r, int d0,
                         int d1, float scale, int32_t *ring, int32_t *acc, float *out,
                         int32_t *best)
{
    const int64_t plane = (int64_t)H * W;
    const int K = 2 * r + 1;
    int32_t *sum = acc, *dist = acc + W;
    for (int d = d0; d < d1; d++) {
        float *o = out ? out + (int64_t)(d - d0) * plane : 0;
        for (int x = 0; x < W; x++) sum[x] = 0;
        for (int yy = 0; yy < r && yy < H; yy++) {
            int32_t *row = ring + (int64_t)(yy % K) * W;
            row_distances(l + (int64_t)yy * W, rc + (int64_t)yy * W, W, d, dist);
            row_box(dist, W, r, row);
            for (int x = 0; x < W; x++) sum[x] += row[x];
        }
        for (int y = 0; y < H; y++) {
            int yy = y + r;
            if (yy < H) {
                int32_t *row = ring + (int64_t)(yy % K) * W;
                row_distances(l + (int64_t)yy * W, rc + (int64_t)yy * W, W, d, dist);
                row_box(dist, W, r, row);
                for (int x = 0; x < W; x++) sum[x] += row[x];
            }
            if (o) {
                float *line = o + (int64_t)y * W;
                for (int x = 0; x < W; x++) line[x] = (float)sum[x] * scale;
            }
            if (best) {
                int32_t *line = best + (int64_t)y * W;
                for (int x = 0; x < W; x++) line[x] = sum[x] < line[x] ? sum[x] : line[x];
            }
            if (y - r >= 0) {
                const int32_t *row = ring + (int64_t)((y - r) % K) * W;
                for (int x = 0; x < W; x++) sum[x] -= row[x];
            }
        }
    }
}

/* Winner-take-all of both views for rows y0..y1-1 of a D x H x W volume, as
 * revlight.matching.base.winner_take_all: the lowest cost, ties to the smaller d, NaN as
 * +inf, 0 where no candidate is finite. The right view's pixel x reads cost[d, y, x + d].
 * best, arg: W-element buffers. left, right: H x W float32 disparities. */
void rl_wta(const float *cost, int D, int H, int W, int y0, int y1, float *left, float *right,
            float *best, int32_t *arg)
{
    const int64_t plane = (int64_t)H * W;
    for (int y = y0; y < y1; y++) {
        for (int view = 0; view < 2; view++) {
            for (int x = 0; x < W; x++) { best[x] = INFINITY; arg[x] = 0; }
            for (int d = 0; d < D; d++) {
                const float *c = cost + d * plane + (int64_t)y * W;
                if (view == 1) {
                    if (d >= W) break;
                    c += d;
                }
                int n = view == 1 ? W - d : W;
                for (int x = 0; x < n; x++) {
                    int better = c[x] < best[x];
                    best[x] = better ? c[x] : best[x];
                    arg[x] = better ? d : arg[x];
                }
            }
            float *o = (view == 0 ? left : right) + (int64_t)y * W;
            for (int x = 0; x < W; x++) o[x] = isfinite(best[x]) ? (float)arg[x] : 0.0f;
        }
    }
}

/* The program's second local minimum, as confidence.second_minimum_index: candidate d is
 * a local minimum when its cost is strictly below both neighbours' (the one neighbour at
 * d = 0 and d = D - 1); the lowest one other than own (ties to the smaller d), 0 when there
 * is none. Rows y0..y1-1; own and out are H x W int64; best a W-float buffer. */
void rl_second_minimum_index(const float *cost, const int64_t *own, int D, int H, int W,
                             int y0, int y1, int64_t *out, float *best)
{
    const int64_t plane = (int64_t)H * W;
    for (int y = y0; y < y1; y++) {
        const int64_t *o = own + (int64_t)y * W;
        int64_t *idx = out + (int64_t)y * W;
        for (int x = 0; x < W; x++) { best[x] = INFINITY; idx[x] = 0; }
        for (int d = 0; d < D; d++) {
            const float *c = cost + d * plane + (int64_t)y * W;
            const float *prev = d > 0 ? c - plane : 0;
            const float *next = d < D - 1 ? c + plane : 0;
            for (int x = 0; x < W; x++) {
                int minimum = (!prev || c[x] < prev[x]) && (!next || c[x] < next[x]) &&
                              o[x] != d && c[x] < best[x];
                best[x] = minimum ? c[x] : best[x];
                idx[x] = minimum ? d : idx[x];
            }
        }
    }
}

/* The program's APKR window sums for rows y0..y1-1: for each pixel p, the sum over the
 * in-image pixels q of its window of (cost[c2(p), q] + eps) / (cost[c1(p), q] + eps).
 * c1, c2: H x W int64 candidates in 0..D-1; out: H x W float32. The sum is accumulated per
 * window column (partial sums that the compiler vectorises), then added up. */
void rl_apkr_window_sums(const float *cost, const int64_t *c1, const int64_t *c2, int D,
                         int H, int W, int window, float eps, int y0, int y1, float *out)
{
    const int64_t plane = (int64_t)H * W;
    const int r = window / 2;
    float partial[1024];
    (void)D;
    for (int y = y0; y < y1; y++) {
        int ya = y - r < 0 ? 0 : y - r, yb = y + r >= H ? H - 1 : y + r;
        for (int x = 0; x < W; x++) {
            int xa = x - r < 0 ? 0 : x - r, xb = x + r >= W ? W - 1 : x + r;
            int n = xb - xa + 1;
            const float *den = cost + c1[(int64_t)y * W + x] * plane;
            const float *num = cost + c2[(int64_t)y * W + x] * plane;
            for (int k = 0; k < n; k++) partial[k] = 0.0f;
            for (int yy = ya; yy <= yb; yy++) {
                const float *a = num + (int64_t)yy * W + xa;
                const float *b = den + (int64_t)yy * W + xa;
                for (int k = 0; k < n; k++) partial[k] += (a[k] + eps) / (b[k] + eps);
            }
            float s = 0.0f;
            for (int k = 0; k < n; k++) s += partial[k];
            out[(int64_t)y * W + x] = s;
        }
    }
}

/* DA's counts for rows y0..y1-1: the pixels s of each window with lo < s < hi (lo, hi: the
 * centre's bounds, H x W), read off padded: (H + 2r) x (W + 2r), NaN outside the image
 * (never counted). out: H x W int32. */
void rl_count_between(const float *padded, const float *lo, const float *hi, int H, int W,
                      int window, int y0, int y1, int32_t *out)
{
    const int PW = W + window - 1;
    for (int y = y0; y < y1; y++) {
        const float *l = lo + (int64_t)y * W, *h = hi + (int64_t)y * W;
        int32_t *o = out + (int64_t)y * W;
        for (int x = 0; x < W; x++) o[x] = 0;
        for (int dy = 0; dy < window; dy++) {
            for (int dx = 0; dx < window; dx++) {
                const float *s = padded + (int64_t)(y + dy) * PW + dx;
                for (int x = 0; x < W; x++) o[x] += (s[x] > l[x]) & (s[x] < h[x]);
            }
        }
    }
}

/* MED's counts for rows y0..y1-1: the window pixels s with s <= upper (at_most) and with
 * s < lower (below), read off padded as rl_count_between. */
void rl_median_counts(const float *padded, const float *upper, const float *lower, int H,
                      int W, int window, int y0, int y1, int32_t *at_most, int32_t *below)
{
    const int PW = W + window - 1;
    for (int y = y0; y < y1; y++) {
        const float *u = upper + (int64_t)y * W, *l = lower + (int64_t)y * W;
        int32_t *a = at_most + (int64_t)y * W, *b = below + (int64_t)y * W;
        for (int x = 0; x < W; x++) { a[x] = 0; b[x] = 0; }
        for (int dy = 0; dy < window; dy++) {
            for (int dx = 0; dx < window; dx++) {
                const float *s = padded + (int64_t)(y + dy) * PW + dx;
                for (int x = 0; x < W; x++) {
                    a[x] += s[x] <= u[x];
                    b[x] += s[x] < l[x];
                }
            }
        }
    }
}

/* DS's counts for rows y0..y1-1: the number of distinct values among each window's
 * in-image pixels. value: H x W int64 in 0..maxv; counts: a maxv + 1 int32 buffer. The
 * window slides along the row: one column enters and one leaves per pixel. */
void rl_distinct(const int64_t *value, int H, int W, int window, int maxv, int y0, int y1,
                 int32_t *counts, int32_t *out)
{
    const int r = window / 2;
    for (int y = y0; y < y1; y++) {
        int ya = y - r < 0 ? 0 : y - r, yb = y + r >= H ? H - 1 : y + r;
        int distinct = 0;
        for (int v = 0; v <= maxv; v++) counts[v] = 0;
        for (int c = 0; c <= r && c < W; c++)
            for (int yy = ya; yy <= yb; yy++)
                if (counts[value[(int64_t)yy * W + c]]++ == 0) distinct++;
        for (int x = 0; x < W; x++) {
            out[(int64_t)y * W + x] = distinct;
            int gone = x - r, come = x + r + 1;
            if (gone >= 0)
                for (int yy = ya; yy <= yb; yy++)
                    if (--counts[value[(int64_t)yy * W + gone]] == 0) distinct--;
            if (come < W)
                for (int yy = ya; yy <= yb; yy++)
                    if (counts[value[(int64_t)yy * W + come]]++ == 0) distinct++;
        }
    }
}

/* Census codes of rows y0..y1-1, as revlight.matching.census.census_transform: neighbour k
 * of the window in raster order (the centre skipped) sets bit n - 1 - k when it is darker
 * than the centre (inclusive: not brighter). padded: the grey image (H + 2r) x (W + 2r),
 * its border replicated; zero_border: code 0 within r of the image border. */
void rl_census(const float *padded, int H, int W, int window, int inclusive, int zero_border,
               int y0, int y1, int32_t *out)
{
    const int r = window / 2, PW = W + 2 * r;
    for (int y = y0; y < y1; y++) {
        int32_t *o = out + (int64_t)y * W;
        const float *c = padded + (int64_t)(y + r) * PW + r;
        for (int x = 0; x < W; x++) o[x] = 0;
        if (zero_border && (y < r || y >= H - r)) continue;
        int bit = window * window - 2;
        for (int dy = 0; dy < window; dy++) {
            for (int dx = 0; dx < window; dx++) {
                if (dy == r && dx == r) continue;
                const float *n = padded + (int64_t)(y + dy) * PW + dx;
                if (inclusive)
                    for (int x = 0; x < W; x++) o[x] |= (int32_t)(n[x] <= c[x]) << bit;
                else
                    for (int x = 0; x < W; x++) o[x] |= (int32_t)(n[x] < c[x]) << bit;
                bit--;
            }
        }
        if (zero_border) {
            for (int x = 0; x < r && x < W; x++) o[x] = 0;
            for (int x = W - r > 0 ? W - r : 0; x < W; x++) o[x] = 0;
        }
    }
}
