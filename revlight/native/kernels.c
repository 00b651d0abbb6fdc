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
#include <string.h>

/* APKR: the program's window side, and the tiles its pixels are summed in. */
#define APKR_WINDOW 25
#ifndef APKR_TILE_ROWS
#define APKR_TILE_ROWS 64
#endif
#ifndef APKR_TILE_COLS
#define APKR_TILE_COLS 16
#endif

static inline int32_t popcount32(uint32_t v)
{
#if defined(__AVX512VPOPCNTDQ__) && defined(__AVX512VL__)
    return __builtin_popcount(v);     /* vectorised as vpopcntd */
#else
    v = v - ((v >> 1) & 0x55555555u);
    v = (v & 0x33333333u) + ((v >> 2) & 0x33333333u);
    v = (v + (v >> 4)) & 0x0F0F0F0Fu;
    return (int32_t)((v * 0x01010101u) >> 24);
#endif
}

/* Hamming distances of shift d for columns a..b-1 of one row: left x against right x - d,
 * a right column outside the image being column 0 (the BMVC 2017 program's rule). */
static void row_distances(const int32_t *l, const int32_t *rc, int W, int d, int a, int b,
                          int32_t *out)
{
    int lo = d > 0 ? d : 0;           /* first x with 0 <= x - d */
    int hi = d < 0 ? W + d : W;       /* one past the last x with x - d < W */
    if (hi < lo) hi = lo;
    lo = lo < a ? a : lo > b ? b : lo;
    hi = hi < lo ? lo : hi > b ? b : hi;
    const uint32_t first = (uint32_t)rc[0];
    for (int x = a; x < lo; x++) out[x] = popcount32((uint32_t)l[x] ^ first);
    for (int x = lo; x < hi; x++) out[x] = popcount32((uint32_t)l[x] ^ (uint32_t)rc[x - d]);
    for (int x = hi; x < b; x++) out[x] = popcount32((uint32_t)l[x] ^ first);
}

/* Sums over the block-wide windows of columns c0..c1-1 of a row, cells outside the row
 * counting 0 (in must hold columns c0 - r..c1 + r - 1 that lie in the row). */
static void row_box(const int32_t *in, int W, int r, int c0, int c1, int32_t *out)
{
    int a = r > c0 ? r : c0, b = W - r < c1 ? W - r : c1;
    if (a > c1) a = c1;
    if (b < a) b = a;
    for (int x = c0; x < a; x++) {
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
    for (int x = b; x < c1; x++) {
        int32_t s = 0;
        for (int k = -r; k <= r; k++) if (x + k >= 0 && x + k < W) s += in[x + k];
        out[x] = s;
    }
}

/* Box sums (in-image cells, zero outside) of the Hamming distances of the shifts d0..d1-1
 * of left codes l against right codes rc, both H x W, at columns c0..c1-1. ring: a
 * (2r + 1) x W int32 buffer (the row sums of the rows the box spans), acc: 2 x W int32.
 * When out is not NULL, shift d0 + k is written to out + k * H * W as float32 sum * scale
 * (one float32 multiply, as torch's); when best is not NULL, it is lowered to the integer
 * sums where they are smaller, and with mirror (d > 0, l and rc the same image) also at
 * x - d where the box of x - d at shift -d holds the same pairs of cells (r <= x - d and
 * x + r < W: no cell outside the image, no column replaced by column 0). The box slides
 * down the image: each row's sums enter once and leave once. */
void rl_census_box_costs(const int32_t *l, const int32_t *rc, int H, int W, int r, int d0,
                         int d1, int c0, int c1, int mirror, float scale, int32_t *ring,
                         int32_t *acc, float *out, int32_t *best)
{
    const int64_t plane = (int64_t)H * W;
    const int K = 2 * r + 1;
    const int a = c0 - r > 0 ? c0 - r : 0, b = c1 + r < W ? c1 + r : W;
    int32_t *sum = acc, *dist = acc + W;
    if (c1 <= c0) return;
    for (int d = d0; d < d1; d++) {
        float *o = out ? out + (int64_t)(d - d0) * plane : 0;
        int m0 = r + d, m1 = W - r;   /* the columns x whose sums also hold for x - d, -d */
        for (int x = c0; x < c1; x++) sum[x] = 0;
        for (int yy = 0; yy < r && yy < H; yy++) {
            int32_t *row = ring + (int64_t)(yy % K) * W;
            row_distances(l + (int64_t)yy * W, rc + (int64_t)yy * W, W, d, a, b, dist);
            row_box(dist, W, r, c0, c1, row);
            for (int x = c0; x < c1; x++) sum[x] += row[x];
        }
        for (int y = 0; y < H; y++) {
            int yy = y + r;
            if (yy < H) {
                int32_t *row = ring + (int64_t)(yy % K) * W;
                row_distances(l + (int64_t)yy * W, rc + (int64_t)yy * W, W, d, a, b, dist);
                row_box(dist, W, r, c0, c1, row);
                for (int x = c0; x < c1; x++) sum[x] += row[x];
            }
            if (o) {
                float *line = o + (int64_t)y * W;
                for (int x = c0; x < c1; x++) line[x] = (float)sum[x] * scale;
            }
            if (best) {
                int32_t *line = best + (int64_t)y * W;
                for (int x = c0; x < c1; x++) line[x] = sum[x] < line[x] ? sum[x] : line[x];
                if (mirror && d > 0) {
                    int32_t *back = line - d;
                    for (int x = m0 > c0 ? m0 : c0; x < (m1 < c1 ? m1 : c1); x++)
                        back[x] = sum[x] < back[x] ? sum[x] : back[x];
                }
            }
            if (y - r >= 0) {
                const int32_t *row = ring + (int64_t)((y - r) % K) * W;
                for (int x = c0; x < c1; x++) sum[x] -= row[x];
            }
        }
    }
}

/* Winner-take-all of both views for rows y0..y1-1 of a D x H x W volume, as
 * revlight.matching.base.winner_take_all: the lowest cost, ties to the smaller d, NaN as
 * +inf, 0 where no candidate is finite. The right view's pixel x reads cost[d, y, x + d].
 * The rows go in bands of `band`, each plane's rows of a band read together (a long run of
 * memory rather than one row per plane). best, arg: 2 x band x W-element buffers. left,
 * right: H x W float32 disparities. */
void rl_wta(const float *cost, int D, int H, int W, int y0, int y1, int band, float *left,
            float *right, float *best, int32_t *arg)
{
    const int64_t plane = (int64_t)H * W;
    float *bl = best, *br = best + (int64_t)band * W;
    int32_t *al = arg, *ar = arg + (int64_t)band * W;
    for (int yb = y0; yb < y1; yb += band) {
        const int n = yb + band < y1 ? band : y1 - yb;
        const int64_t cells = (int64_t)n * W;
        for (int64_t i = 0; i < cells; i++) { bl[i] = br[i] = INFINITY; al[i] = ar[i] = 0; }
        for (int d = 0; d < D; d++) {
            const float *c = cost + d * plane + (int64_t)yb * W;
            for (int i = 0; i < n; i++) {
                const float *restrict row = c + (int64_t)i * W;
                float *restrict b0 = bl + (int64_t)i * W, *restrict b1 = br + (int64_t)i * W;
                int32_t *restrict a0 = al + (int64_t)i * W, *restrict a1 = ar + (int64_t)i * W;
                for (int x = 0; x < W; x++) {
                    int better = row[x] < b0[x];
                    b0[x] = better ? row[x] : b0[x];
                    a0[x] = better ? d : a0[x];
                }
                for (int x = 0; x < W - d; x++) {
                    int better = row[x + d] < b1[x];
                    b1[x] = better ? row[x + d] : b1[x];
                    a1[x] = better ? d : a1[x];
                }
            }
        }
        float *o = left + (int64_t)yb * W, *q = right + (int64_t)yb * W;
        for (int64_t i = 0; i < cells; i++) {
            o[i] = isfinite(bl[i]) ? (float)al[i] : 0.0f;
            q[i] = isfinite(br[i]) ? (float)ar[i] : 0.0f;
        }
    }
}

/* The program's second local minimum, as confidence.second_minimum_index: candidate d is
 * a local minimum when its cost is strictly below both neighbours' (the one neighbour at
 * d = 0 and d = D - 1); the lowest one other than own (ties to the smaller d), 0 when there
 * is none. Rows y0..y1-1 in bands of `band` (as rl_wta); own and out are H x W int64; best
 * a band x W-float buffer. */
void rl_second_minimum_index(const float *cost, const int64_t *own, int D, int H, int W,
                             int y0, int y1, int band, int64_t *out, float *best)
{
    const int64_t plane = (int64_t)H * W;
    for (int yb = y0; yb < y1; yb += band) {
        const int n = yb + band < y1 ? band : y1 - yb;
        const int64_t cells = (int64_t)n * W;
        const int64_t *o = own + (int64_t)yb * W;
        int64_t *idx = out + (int64_t)yb * W;
        for (int64_t i = 0; i < cells; i++) { best[i] = INFINITY; idx[i] = 0; }
        for (int d = 0; d < D; d++) {
            const float *restrict c = cost + d * plane + (int64_t)yb * W;
            const float *restrict prev = d > 0 ? c - plane : 0;
            const float *restrict next = d < D - 1 ? c + plane : 0;
            if (prev && next) {
                for (int64_t i = 0; i < cells; i++) {
                    int minimum = c[i] < prev[i] && c[i] < next[i] && o[i] != d && c[i] < best[i];
                    best[i] = minimum ? c[i] : best[i];
                    idx[i] = minimum ? d : idx[i];
                }
            } else {
                for (int64_t i = 0; i < cells; i++) {
                    int minimum = (!prev || c[i] < prev[i]) && (!next || c[i] < next[i]) &&
                                  o[i] != d && c[i] < best[i];
                    best[i] = minimum ? c[i] : best[i];
                    idx[i] = minimum ? d : idx[i];
                }
            }
        }
    }
}

/* The program's APKR window sums for rows y0..y1-1: for each pixel p, the sum over the
 * in-image pixels q of its window of (cost[c2(p), q] + eps) / (cost[c1(p), q] + eps).
 * c1, c2: H x W int64 candidates in 0..D-1; out: H x W float32. The sum is accumulated per
 * window column (partial sums that the compiler vectorises), then added up. The pixels go
 * in tiles of APKR_TILE_ROWS x APKR_TILE_COLS, so that the planes' rows that neighbouring
 * windows share are read while still in cache (each pixel's sum is the same). */
void rl_apkr_window_sums(const float *cost, const int64_t *c1, const int64_t *c2, int D,
                         int H, int W, int window, float eps, int y0, int y1, float *out)
{
    const int64_t plane = (int64_t)H * W;
    const int r = window / 2;
    float partial[1024];
    (void)D;
    for (int ty = y0; ty < y1; ty += APKR_TILE_ROWS) {
        int ty1 = ty + APKR_TILE_ROWS < y1 ? ty + APKR_TILE_ROWS : y1;
        for (int tx = 0; tx < W; tx += APKR_TILE_COLS) {
            int tx1 = tx + APKR_TILE_COLS < W ? tx + APKR_TILE_COLS : W;
            for (int y = ty; y < ty1; y++) {
                int ya = y - r < 0 ? 0 : y - r, yb = y + r >= H ? H - 1 : y + r;
                for (int x = tx; x < tx1; x++) {
                    int xa = x - r < 0 ? 0 : x - r, xb = x + r >= W ? W - 1 : x + r;
                    int n = xb - xa + 1;
                    const float *den = cost + c1[(int64_t)y * W + x] * plane;
                    const float *num = cost + c2[(int64_t)y * W + x] * plane;
                    float s = 0.0f;
                    if (n == APKR_WINDOW) {
                        /* The program's window, whole: a loop of constant length, which the
                         * compiler vectorises without remainder loops (the same sums). */
                        float whole[APKR_WINDOW] = {0};
                        for (int yy = ya; yy <= yb; yy++) {
                            const float *a = num + (int64_t)yy * W + xa;
                            const float *b = den + (int64_t)yy * W + xa;
                            for (int k = 0; k < APKR_WINDOW; k++)
                                whole[k] += (a[k] + eps) / (b[k] + eps);
                        }
                        for (int k = 0; k < APKR_WINDOW; k++) s += whole[k];
                    } else {
                        for (int k = 0; k < n; k++) partial[k] = 0.0f;
                        for (int yy = ya; yy <= yb; yy++) {
                            const float *a = num + (int64_t)yy * W + xa;
                            const float *b = den + (int64_t)yy * W + xa;
                            for (int k = 0; k < n; k++) partial[k] += (a[k] + eps) / (b[k] + eps);
                        }
                        for (int k = 0; k < n; k++) s += partial[k];
                    }
                    out[(int64_t)y * W + x] = s;
                }
            }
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

/* ---- Semi-global matching (revlight/matching/sgm.py, aggregate and _scan) ----
 *
 * Volumes here are H x W x N (candidates innermost). The state of a direction at a pixel
 * is a slot of N + 2 floats: +inf, L_r(p, .) - min_k L_r(p, k), +inf, so that candidates -1
 * and N have no neighbour; a zero slot is a path start. Each step computes, in torch's
 * float32 order,
 *     step = min(min(S[d-1], S[d+1]) + p1, S[d]);  step = min(step, P);  step += C(p, d)
 * and the new state step - min_d step. */

/* A float's bits as an int32 of the same order (negative floats mirrored), so that the
 * minimum over candidates is an integer minimum, which compilers vectorise without
 * fast-math (values here are never NaN). */
static inline int32_t sgm_key(float f)
{
    int32_t i;
    memcpy(&i, &f, sizeof i);
    return i ^ ((i >> 31) & 0x7fffffff);
}

static inline float sgm_unkey(int32_t i)
{
    float f;
    i ^= (i >> 31) & 0x7fffffff;
    memcpy(&f, &i, sizeof f);
    return f;
}

/* One direction's L_r(p, .) into out from its predecessor's slot s, added to acc (stored
 * when first); returns min_d L_r(p, d). */
static float sgm_step(const float *restrict s, const float *restrict c, int N, float p1,
                      float P, int first, float *restrict out, float *restrict acc)
{
    int32_t low = INT32_MAX;
    for (int d = 0; d < N; d++) {
        float a = s[d] < s[d + 2] ? s[d] : s[d + 2];
        a = a + p1;
        a = s[d + 1] < a ? s[d + 1] : a;
        a = P < a ? P : a;
        a = a + c[d];
        out[d] = a;
        acc[d] = first ? a : acc[d] + a;
        int32_t k = sgm_key(a);
        low = k < low ? k : low;
    }
    return sgm_unkey(low);
}

/* The new state slot: step - low (the slot may be the one the step read). */
static void sgm_keep(const float *restrict step, float low, int N, float *restrict slot)
{
    for (int d = 0; d < N; d++) slot[d + 1] = step[d] - low;
}

/* The adaptive P2 of a step from grey level gp to g, as torch computes it:
 * max(reciprocal(|g - gp| * 255 + 1) * p2, p1), one float32 rounding per operation. */
static float sgm_penalty(float g, float gp, float p1, float p2)
{
    float t = fabsf(g - gp) * 255.0f;
    t = t + 1.0f;
    t = 1.0f / t;
    t = t * p2;
    return t < p1 ? p1 : t;
}

/* Floats of rl_sgm_pass's scratch: (3W + H + 2) slots of N + 2, and 3N. */
static int64_t sgm_scratch_floats(int H, int W, int N)
{
    return (int64_t)(3 * (int64_t)W + H + 2) * (N + 2) + 3 * (int64_t)N;
}

/* SGM's pixel costs of left pixel x (revlight.matching.sgm.pixel_costs, block 1): the
 * Hamming distances of its census code and right x - d as float32, min(distance,
 * impossible), and impossible where x - d < 0. rc: the right row's codes. */
static void sgm_census_costs(uint32_t code, const int32_t *rc, int x, int N, float impossible,
                             float *restrict out)
{
    const int n = x + 1 < N ? x + 1 : N;   /* the candidates with x - d >= 0 */
    for (int d = 0; d < n; d++) {
        float c = (float)popcount32(code ^ (uint32_t)rc[x - d]);
        out[d] = impossible < c ? impossible : c;
    }
    for (int d = n; d < N; d++) out[d] = impossible;
}

/* One of SGM's two passes over one image, adding its directions' L_r into total.
 *
 * Forward (backward = 0): rows top to bottom, x left to right, the directions (dy, dx) =
 * (0, 1), (1, 0) and, for 8 paths, (1, -1), (1, 1) (a path runs from p - r to p).
 * Backward: the same in the image turned by 180 degrees, i.e. (0, -1), (-1, 0), (-1, 1),
 * (-1, -1). In the pass's own coordinates (v, u) the states are kept in place: (0, 1) one
 * slot, (1, 0) slot u, (1, -1) slot u (read from u + 1, not yet overwritten), (1, 1) slot
 * u + H - v (row v - 1's pixel u - 1 left it there), so each slot is read once and then
 * overwritten; slots never written are path starts.
 *
 * The pixel costs: cost (H x W x N float32), or, where cost is NULL, the census codes
 * left and right (H x W int32) as sgm_census_costs computes them. grey: H x W (the
 * adaptive P2, 0 outside the image) or NULL (P = p2). total: H x W x N.
 *
 * Each pixel's directions are summed in acc, then stored into total or added to it: claims
 * (H int32, zero before the first pass) says per row whether the other pass has been there
 * (0 untouched, 1 being written, 2 written), so that the two passes may run at the same
 * time on two threads and total is forward + backward either way. With mask, the second
 * pass on a row sets the sums of the impossible candidates d > x to +inf once it has added
 * its own. scratch: sgm_scratch_floats(H, W, N) floats. */
void rl_sgm_pass(const float *cost, const int32_t *left, const int32_t *right,
                 float impossible, const float *grey, int H, int W, int N, float p1, float p2,
                 int paths, int backward, int mask, float *total, int32_t *claims,
                 float *scratch)
{
    const int64_t S = N + 2;
    float *hs = scratch;                       /* 1 slot: (0, 1) */
    float *vs = hs + S;                        /* W slots: (1, 0) */
    float *bs = vs + (int64_t)W * S;           /* W + 1 slots: (1, -1) */
    float *as = bs + (int64_t)(W + 1) * S;     /* W + H slots: (1, 1) */
    float *step = as + (int64_t)(W + H) * S;   /* N */
    float *acc = step + N;                     /* N */
    float *pixel = acc + N;                    /* N: the census costs */
    const int diagonal = paths == 8;
    const int64_t slots = 3 * (int64_t)W + H + 2;
    for (int64_t i = 0; i < slots; i++) {
        float *slot = hs + i * S;
        slot[0] = INFINITY;
        for (int d = 0; d < N; d++) slot[d + 1] = 0.0f;
        slot[N + 1] = INFINITY;
    }
    for (int v = 0; v < H; v++) {
        const int y = backward ? H - 1 - v : v;
        const int yp = backward ? y + 1 : y - 1;      /* the previous row, in the image */
        int expected = 0;
        const int first = __atomic_compare_exchange_n(&claims[y], &expected, 1, 0,
                                                      __ATOMIC_ACQ_REL, __ATOMIC_ACQUIRE);
        if (!first)
            while (__atomic_load_n(&claims[y], __ATOMIC_ACQUIRE) != 2) {}
        for (int d = 0; d < N; d++) hs[d + 1] = 0.0f;   /* a row's path starts */
        for (int u = 0; u < W; u++) {
            const int x = backward ? W - 1 - u : u;
            const int xl = backward ? x + 1 : x - 1;  /* the previous column, in the image */
            const int xr = backward ? x - 1 : x + 1;
            const int64_t at = (int64_t)y * W + x;
            float *restrict t = total + at * N;
            if (u + 1 < W) {
                /* The next pixel's sums and costs: the streams from memory. */
                const int64_t next = (backward ? -1 : 1) * (int64_t)N;
                for (int64_t k = 0; k < (int64_t)N * (int64_t)sizeof(float); k += 64) {
                    __builtin_prefetch((const char *)(t + next) + k, 1, 2);
                    if (cost) __builtin_prefetch((const char *)(cost + at * N + next) + k, 0, 2);
                }
            }
            const float *c = pixel;
            if (cost)
                c = cost + at * N;
            else
                sgm_census_costs((uint32_t)left[at], right + (int64_t)y * W, x, N, impossible,
                                 pixel);
            float P0 = p2, P1 = p2, P2 = p2, P3 = p2;
            if (grey) {
                const float *g = grey + (int64_t)y * W;
                const float *gp = v > 0 ? grey + (int64_t)yp * W : 0;
                P0 = sgm_penalty(g[x], u > 0 ? g[xl] : 0.0f, p1, p2);
                P1 = sgm_penalty(g[x], gp ? gp[x] : 0.0f, p1, p2);
                P2 = sgm_penalty(g[x], gp && u < W - 1 ? gp[xr] : 0.0f, p1, p2);
                P3 = sgm_penalty(g[x], gp && u > 0 ? gp[xl] : 0.0f, p1, p2);
            }
            float low = sgm_step(hs, c, N, p1, P0, 1, step, acc);
            sgm_keep(step, low, N, hs);
            float *slot = vs + u * S;
            low = sgm_step(slot, c, N, p1, P1, 0, step, acc);
            sgm_keep(step, low, N, slot);
            if (diagonal) {
                low = sgm_step(bs + (u + 1) * S, c, N, p1, P2, 0, step, acc);
                sgm_keep(step, low, N, bs + u * S);
                slot = as + (u + H - v) * S;
                low = sgm_step(slot, c, N, p1, P3, 0, step, acc);
                sgm_keep(step, low, N, slot);
            }
            if (first) {
                for (int d = 0; d < N; d++) t[d] = acc[d];
            } else {
                for (int d = 0; d < N; d++) t[d] += acc[d];
                if (mask)
                    for (int d = x + 1; d < N; d++) t[d] = INFINITY;
            }
        }
        if (first) __atomic_store_n(&claims[y], 2, __ATOMIC_RELEASE);
    }
}

/* Winner-take-all of both views for rows y0..y1-1 of an H x W x D volume (candidates
 * innermost: SGM's), as rl_wta: the lowest cost, ties to the smaller d, NaN as +inf, 0
 * where no candidate is finite. Left pixel x: the minimum of its candidates' order keys
 * (sgm_key, NaN as +inf), then the first d that holds it. Right pixel x - d reads
 * candidate d of left pixel x: the left pixels in order update the right view's best and
 * arg (W each), so each right pixel meets its candidates in the order of d. */
void rl_wta_last(const float *cost, int D, int H, int W, int y0, int y1, float *left,
                 float *right, float *best, int32_t *arg)
{
    (void)H;
    const int32_t none = sgm_key(INFINITY);
    for (int y = y0; y < y1; y++) {
        const float *row = cost + (int64_t)y * W * D;
        float *restrict bl = best;
        int32_t *restrict al = arg;
        for (int x = 0; x < W; x++) { bl[x] = INFINITY; al[x] = 0; }
        float *restrict o = left + (int64_t)y * W;
        for (int x = 0; x < W; x++) {
            const float *restrict c = row + (int64_t)x * D;
            int32_t low = none;
            for (int d = 0; d < D; d++) {
                int32_t k = c[d] != c[d] ? none : sgm_key(c[d]);
                low = k < low ? k : low;
            }
            int32_t at = D;
            for (int d = 0; d < D; d++) {
                int32_t k = c[d] != c[d] ? none : sgm_key(c[d]);
                int32_t here = k == low ? d : D;
                at = here < at ? here : at;
            }
            o[x] = low < none ? (float)at : 0.0f;
            const int i0 = x - D + 1 > 0 ? x - D + 1 : 0;   /* right pixels i = x - d >= 0 */
            for (int i = i0; i <= x; i++) {
                const float v = c[x - i];
                const int better = v < bl[i];
                bl[i] = better ? v : bl[i];
                al[i] = better ? x - i : al[i];
            }
        }
        float *restrict r = right + (int64_t)y * W;
        for (int x = 0; x < W; x++) r[x] = isfinite(bl[x]) ? (float)al[x] : 0.0f;
    }
}

/* SGM's sub-pixel refinement (revlight.matching.sgm.subpixel_refine) of rows y0..y1-1 of
 * one image: d = round(disparity) (to even, as torch), the costs c(d-1), c(d), c(d+1) at
 * column x (left view) or x + candidate (right view), +inf outside the volume or the
 * image, and disparity + (c(d-1) - c(d+1)) / (2 (c(d-1) - 2 c(d) + c(d+1))) clamped to
 * +-0.5 where both neighbours are finite, the curvature is > 0 and d > 0, else disparity;
 * one float32 operation per statement, in torch's order. cost: element strides sd, sy,
 * sx; disparity, out: H x W. */
void rl_subpixel(const float *cost, int64_t sd, int64_t sy, int64_t sx, int D, int H, int W,
                 const float *disparity, int right, int y0, int y1, float *out)
{
    (void)H;
    for (int y = y0; y < y1; y++) {
        for (int x = 0; x < W; x++) {
            const float v = disparity[(int64_t)y * W + x];
            const int64_t d = (int64_t)nearbyintf(v);
            float c[3];
            for (int k = 0; k < 3; k++) {
                const int64_t cand = d + k - 1, col = right ? x + cand : x;
                c[k] = cand >= 0 && cand < D && col >= 0 && col < W
                           ? cost[cand * sd + (int64_t)y * sy + col * sx]
                           : INFINITY;
            }
            float twice = 2.0f * c[1];
            float curvature = c[0] - twice;
            curvature = curvature + c[2];
            const int fit = isfinite(c[0]) && isfinite(c[2]) && curvature > 0.0f && d > 0;
            float offset = 0.0f;
            if (fit) {
                const float num = c[0] - c[2];
                const float den = 2.0f * curvature;
                offset = num / den;
                offset = offset < -0.5f ? -0.5f : offset;
                offset = offset > 0.5f ? 0.5f : offset;
            }
            out[(int64_t)y * W + x] = v + offset;
        }
    }
}

/* SGM's 3 x 3 median of the valid (> 0) disparities (revlight.matching.sgm.median3x3_valid)
 * for rows y0..y1-1: around each valid pixel, the lower middle of its in-image valid
 * neighbours' sorted values (itself included); 0 at invalid ones. padded: the image with a
 * border of 1, (H + 2) x (W + 2) floats, +inf where no valid value is; valid: the same
 * shape, 1 at the valid values. Each window is sorted by a network of min/max pairs (the
 * +inf at its end), without branches, so the loop over x vectorises. */
#define SGM_SORT(a, b) { float lo_ = v[b] < v[a] ? v[b] : v[a]; \
                         float hi_ = v[b] < v[a] ? v[a] : v[b]; v[a] = lo_; v[b] = hi_; }
void rl_median3x3_valid(const float *disparity, int H, int W, int y0, int y1, float *padded,
                        int32_t *valid, float *out)
{
    const int64_t PW = W + 2;
    for (int pr = y0; pr < y1 + 2; pr++) {   /* the padded rows that rows y0..y1-1 read */
        float *row = padded + pr * PW;
        int32_t *mask = valid + pr * PW;
        const int y = pr - 1;
        for (int64_t i = 0; i < PW; i++) { row[i] = INFINITY; mask[i] = 0; }
        if (y < 0 || y >= H) continue;
        for (int x = 0; x < W; x++) {
            const float value = disparity[(int64_t)y * W + x];
            const int ok = value > 0.0f;
            row[x + 1] = ok ? value : INFINITY;
            mask[x + 1] = ok;
        }
    }
    for (int y = y0; y < y1; y++) {
        const float *r0 = padded + y * PW, *r1 = r0 + PW, *r2 = r1 + PW;
        const int32_t *m0 = valid + y * PW, *m1 = m0 + PW, *m2 = m1 + PW;
        float *restrict o = out + (int64_t)y * W;
        for (int x = 0; x < W; x++) {
            float v[9] = {r0[x], r0[x + 1], r0[x + 2], r1[x], r1[x + 1], r1[x + 2],
                          r2[x], r2[x + 1], r2[x + 2]};
            const int n = m0[x] + m0[x + 1] + m0[x + 2] + m1[x] + m1[x + 1] + m1[x + 2] +
                          m2[x] + m2[x + 1] + m2[x + 2];
            /* A sorting network of 9 (25 pairs). */
            SGM_SORT(0, 3) SGM_SORT(1, 7) SGM_SORT(2, 5) SGM_SORT(4, 8)
            SGM_SORT(0, 7) SGM_SORT(2, 4) SGM_SORT(3, 8) SGM_SORT(5, 6)
            SGM_SORT(0, 2) SGM_SORT(1, 3) SGM_SORT(4, 5) SGM_SORT(7, 8)
            SGM_SORT(1, 4) SGM_SORT(3, 6) SGM_SORT(5, 7)
            SGM_SORT(0, 1) SGM_SORT(2, 4) SGM_SORT(3, 5) SGM_SORT(6, 8)
            SGM_SORT(2, 3) SGM_SORT(4, 5) SGM_SORT(6, 7)
            SGM_SORT(1, 2) SGM_SORT(3, 4) SGM_SORT(5, 6)
            const int k = (n - 1) / 2;   /* 0..4 where the centre is valid */
            float median = k == 0 ? v[0] : k == 1 ? v[1] : k == 2 ? v[2] : k == 3 ? v[3] : v[4];
            o[x] = m1[x + 1] ? median : 0.0f;
        }
    }
}
#undef SGM_SORT

/* Floats of rl_sgm_pass's scratch (for the caller). */
void rl_sgm_scratch(int H, int W, int N, int64_t *floats)
{
    *floats = sgm_scratch_floats(H, W, N);
}

/* monoResMatch's horizontal correlation (revlight.completion.monoresmatch.correlation_1d)
 * for rows y0..y1-1 of one image: out[k, y, x] = sum_c left[c, y, x] * right[c, y, x + s]
 * / C with s = k - md, zero where x + s is outside the row. left, right: C x H x W; out:
 * (2 md + 1) x H x W, or with last H x W x (2 md + 1) (channels-last), through row: a
 * (2 md + 1) x W buffer. The channels are added in order, then divided by C, as torch's
 * sum then division. */
void rl_correlation(const float *left, const float *right, int C, int H, int W, int md,
                    int y0, int y1, int last, float *out, float *row)
{
    const int64_t plane = (int64_t)H * W;
    const int K = 2 * md + 1;
    for (int y = y0; y < y1; y++) {
        for (int k = 0; k < K; k++) {
            const int s = k - md;
            const int x0 = s < 0 ? -s : 0, x1 = s > 0 ? W - s : W;
            float *restrict o = last ? row + (int64_t)k * W : out + k * plane + (int64_t)y * W;
            for (int x = 0; x < W; x++) o[x] = 0.0f;
            for (int c = 0; c < C; c++) {
                const float *restrict l = left + c * plane + (int64_t)y * W;
                const float *restrict r = right + c * plane + (int64_t)y * W + s;
                for (int x = x0; x < x1; x++) o[x] += l[x] * r[x];
            }
            const float n = (float)C;
            for (int x = 0; x < W; x++) o[x] = o[x] / n;
        }
        if (last) {
            float *restrict o = out + (int64_t)y * W * K;
            for (int x = 0; x < W; x++)
                for (int k = 0; k < K; k++) o[(int64_t)x * K + k] = row[(int64_t)k * W + x];
        }
    }
}

/* The gradients of rl_correlation for rows y0..y1-1: grad_left[c, y, x] = sum_k g[k, y, x]
 * / C * right[c, y, x + s], grad_right[c, y, x + s] = sum_k g[k, y, x] / C * left[c, y, x],
 * over the shifts s = k - md that stay inside the row. grad: K x H x W (pixel_stride 0), or
 * channels innermost (K = 2 md + 1 of them), pixel (y, x) at y row_stride + x pixel_stride
 * (a channels-last tensor or a channel slice of one). scaled: a W-float buffer, (K + 1) W
 * floats with channels innermost. */
void rl_correlation_backward(const float *left, const float *right, const float *grad, int C,
                             int H, int W, int md, int y0, int y1, int64_t row_stride,
                             int64_t pixel_stride, float *grad_left, float *grad_right,
                             float *scaled)
{
    const int64_t plane = (int64_t)H * W;
    const float n = (float)C;
    const int K = 2 * md + 1;
    const int grad_last = pixel_stride > 0;
    float *rows = scaled + W;  /* with grad_last: the row's K x W gradients, transposed */
    for (int y = y0; y < y1; y++) {
        if (grad_last) {
            const float *g = grad + (int64_t)y * row_stride;
            for (int x = 0; x < W; x++)
                for (int k = 0; k < K; k++)
                    rows[(int64_t)k * W + x] = g[(int64_t)x * pixel_stride + k];
        }
        for (int c = 0; c < C; c++) {
            float *restrict gl = grad_left + c * plane + (int64_t)y * W;
            float *restrict gr = grad_right + c * plane + (int64_t)y * W;
            for (int x = 0; x < W; x++) { gl[x] = 0.0f; gr[x] = 0.0f; }
        }
        for (int k = 0; k <= 2 * md; k++) {
            const int s = k - md;
            const int x0 = s < 0 ? -s : 0, x1 = s > 0 ? W - s : W;
            if (x1 <= x0) continue;
            const float *restrict g = grad_last ? rows + (int64_t)k * W
                                                : grad + k * plane + (int64_t)y * W;
            float *restrict gs = scaled;
            for (int x = x0; x < x1; x++) gs[x] = g[x] / n;
            for (int c = 0; c < C; c++) {
                const float *restrict l = left + c * plane + (int64_t)y * W;
                const float *restrict r = right + c * plane + (int64_t)y * W + s;
                float *restrict gl = grad_left + c * plane + (int64_t)y * W;
                float *restrict gr = grad_right + c * plane + (int64_t)y * W + s;
                for (int x = x0; x < x1; x++) gl[x] += gs[x] * r[x];
                for (int x = x0; x < x1; x++) gr[x] += gs[x] * l[x];
            }
        }
    }
}

/* The warp's taps at position p of a row of W: columns i and j = i + 1 (W - 1 at most) with
 * weight w of j, i = floor(p) clamped to 0..top = W - 2 (so p = W - 1 reads the last column
 * exactly); 0 where p is outside [0, W - 1]. */
static inline int warp_taps(float p, int W, int top, int *i, int *j, float *w)
{
    if (!(p >= 0.0f && p <= (float)(W - 1))) return 0;
    float l = floorf(p);
    l = l < 0.0f ? 0.0f : l > (float)top ? (float)top : l;
    *w = p - l;
    *i = (int)l;
    *j = *i + 1 < W ? *i + 1 : W - 1;
    return 1;
}

/* monoResMatch's warp (revlight.completion.monoresmatch.sample_horizontal) of channels-last
 * features for rows y0..y1-1 of one image: out[y, x, :] = f[y, l, :] + w (f[y, l + 1, :] -
 * f[y, l, :]) at the position p = x + offset[y, x], l = floor(p) clamped to 0..W - 2 (the
 * last column read exactly at p = W - 1), w = p - l, and 0 where p is outside [0, W - 1]:
 * torch's float32 operations in its order. features, out: H x W x C; offset: H x W. */
void rl_warp_last(const float *features, const float *offset, int H, int W, int C, int y0,
                  int y1, float *out)
{
    const int top = W - 2 > 0 ? W - 2 : 0;
    for (int y = y0; y < y1; y++) {
        const float *row = features + (int64_t)y * W * C;
        for (int x = 0; x < W; x++) {
            float *restrict o = out + ((int64_t)y * W + x) * C;
            int i, j;
            float w;
            if (!warp_taps((float)x + offset[(int64_t)y * W + x], W, top, &i, &j, &w)) {
                for (int c = 0; c < C; c++) o[c] = 0.0f;
                continue;
            }
            const float *restrict a = row + (int64_t)i * C, *restrict b = row + (int64_t)j * C;
            for (int c = 0; c < C; c++) o[c] = a[c] + w * (b[c] - a[c]);
        }
    }
}

/* The reconstruction loss of revlight.losses.photometric, forward and backward with respect
 * to the disparity, streamed over each image's rows: row i is sampled, SSIM is taken at row
 * i - 1 (which needs the sampled rows around it) and the gradient at row i - 2 (which needs
 * SSIM's gradients around it), each in a ring of four rows that stays in cache. Images are
 * C x H x W, maps H x W, row-major.
 *
 * Sampling: recon[c, y, x] = src[c, y, .] sampled linearly at p = x + sign d(y, x), 0 outside
 * the row (grid_sample's bilinear sampling with zero padding at align_corners, whose rows
 * fall on pixel rows exactly), and slope = sign (src(x0 + 1) - src(x0)), the derivative of
 * recon with respect to d. */
static void sample_row(const float *restrict in, const float *restrict d, float s, int W,
                       float *restrict out, float *restrict q)
{
    const float lo = -2.0f, hi = (float)W + 1.0f;
    for (int x = 0; x < W; x++) {
        /* beyond one pixel outside the row both taps are outside and give the same 0;
         * clamped there, the position converts to an integer without overflow (floorf does
         * not vectorise) */
        float p = (float)x + s * d[x];
        p = p < lo ? lo : p;
        p = p > hi ? hi : p;
        const int whole = (int)p;
        const int i0 = (float)whole > p ? whole - 1 : whole;
        const float t = p - (float)i0;
        /* the taps clamped into the row (read always, so that the loop vectorises with
         * gathers), zeroed where they are outside it */
        const int j0 = i0 < 0 ? 0 : i0 > W - 1 ? W - 1 : i0;
        const int j1 = i0 + 1 < 0 ? 0 : i0 + 1 > W - 1 ? W - 1 : i0 + 1;
        const float v0 = in[j0] * (float)(i0 == j0), v1 = in[j1] * (float)(i0 + 1 == j1);
        out[x] = v0 * (1.0f - t) + v1 * t;
        q[x] = s * (v1 - v0);
    }
}

static inline int reflect_index(int i, int n)
{
    return i < 0 ? -i : i >= n ? 2 * n - 2 - i : i;
}

/* The column sums over three rows of the five SSIM statistics (x, y, x^2, y^2, xy), into
 * five rows of P = W + 2 floats, reflection padded by one column. */
static void ssim_columns(const float *restrict ta, const float *restrict tb,
                         const float *restrict tc, const float *restrict ra,
                         const float *restrict rb, const float *restrict rc, int W,
                         float *restrict buf)
{
    const int P = W + 2;
    for (int x = 0; x < W; x++) buf[x + 1] = ta[x] + tb[x] + tc[x];
    for (int x = 0; x < W; x++) buf[P + x + 1] = ra[x] + rb[x] + rc[x];
    for (int x = 0; x < W; x++) buf[2 * P + x + 1] = ta[x] * ta[x] + tb[x] * tb[x] + tc[x] * tc[x];
    for (int x = 0; x < W; x++) buf[3 * P + x + 1] = ra[x] * ra[x] + rb[x] * rb[x] + rc[x] * rc[x];
    for (int x = 0; x < W; x++) buf[4 * P + x + 1] = ta[x] * ra[x] + tb[x] * rb[x] + tc[x] * rc[x];
    for (int k = 0; k < 5; k++) {
        buf[k * P] = buf[k * P + 2];
        buf[k * P + W + 1] = buf[k * P + W - 1];
    }
}

/* One row of SSIM from ssim_columns' sums: the loss terms and the three gradients. */
static void ssim_row(const float *restrict v, const float *restrict t, const float *restrict y,
                     int W, float alpha, float gv, float *restrict gm, float *restrict gyy,
                     float *restrict gxy, float *restrict terms)
{
    const float c1 = 0.01f * 0.01f, c2 = 0.03f * 0.03f, ninth = 1.0f / 9.0f;
    const int P = W + 2;
    const float *restrict vx = v, *restrict vy = v + P, *restrict vxx = v + 2 * P;
    const float *restrict vyy = v + 3 * P, *restrict vxy = v + 4 * P;
    for (int x = 0; x < W; x++) {
        const float mu_x = (vx[x] + vx[x + 1] + vx[x + 2]) * ninth;
        const float mu_y = (vy[x] + vy[x + 1] + vy[x + 2]) * ninth;
        const float exx = (vxx[x] + vxx[x + 1] + vxx[x + 2]) * ninth;
        const float eyy = (vyy[x] + vyy[x + 1] + vyy[x + 2]) * ninth;
        const float exy = (vxy[x] + vxy[x + 1] + vxy[x + 2]) * ninth;
        const float mxy = mu_x * mu_y, mx2 = mu_x * mu_x, my2 = mu_y * mu_y;
        const float a1 = 2 * mxy + c1, a2 = 2 * (exy - mxy) + c2;
        const float b1 = mx2 + my2 + c1, b2 = (exx - mx2) + (eyy - my2) + c2;
        const float den = b1 * b2;
        const float value = (a1 * a2) / den;
        const float clamped = value < -1.0f ? -1.0f : value > 1.0f ? 1.0f : value;
        terms[x] = alpha * (1.0f - clamped) * 0.5f + (1.0f - alpha) * fabsf(t[x] - y[x]);
        const float up = (value >= -1.0f && value <= 1.0f) ? gv : 0.0f;
        gm[x] = up * (2 * mu_x * (a2 - a1) / den - 2 * mu_y * value * (1 / b1 - 1 / b2));
        gyy[x] = -up * value / b2;
        gxy[x] = up * 2 * a1 / den;
    }
}

/* One row of the gradient: the adjoint of the window means of SSIM (each output's three
 * gradients, rows g_above, g_row, g_below (NULL outside the image) plus the rows the
 * reflection padding copied, g_extra (or NULL), spread over its 3 x 3 window and folded back
 * onto the columns the padding copied) plus (1 - alpha) sign(recon - tgt) scale, times the
 * slope, added over channels into out. g rows: 3 x W (mu_y, E[y^2], E[xy]); buf: 3 (W + 2). */
static void gradient_row(const float *g_above, const float *g_row, const float *g_below,
                         const float *g_extra, const float *restrict t,
                         const float *restrict v, const float *restrict q, int W, float l1,
                         float *restrict out, float *restrict buf)
{
    const float ninth = 1.0f / 9.0f;
    const int P = W + 2;
    for (int k = 0; k < 3; k++) {
        float *restrict s = buf + k * P + 1;
        const float *restrict mid = g_row + (int64_t)k * W;
        for (int x = 0; x < W; x++) s[x] = mid[x];
        const float *rows[3] = {g_above, g_below, g_extra};
        for (int i = 0; i < 3; i++) {
            if (!rows[i]) continue;
            const float *restrict r = rows[i] + (int64_t)k * W;
            for (int x = 0; x < W; x++) s[x] += r[x];
        }
        s[-1] = 0.0f;
        s[W] = 0.0f;
    }
    const float *restrict sm = buf, *restrict syy = buf + P, *restrict sxy = buf + 2 * P;
    for (int x = 0; x < W; x++) {
        const float hm = sm[x] + sm[x + 1] + sm[x + 2];
        const float hyy = syy[x] + syy[x + 1] + syy[x + 2];
        const float hxy = sxy[x] + sxy[x + 1] + sxy[x + 2];
        const float diff = v[x] - t[x];
        const float sgn = diff > 0.0f ? 1.0f : diff < 0.0f ? -1.0f : 0.0f;
        const float dr = (hm + 2 * v[x] * hyy + t[x] * hxy) * ninth + l1 * sgn;
        out[x] += q[x] * dr;
    }
    /* columns 1 and W - 2 also receive the padding's copies of columns 0 and W - 1 */
    const int fold[2] = {1, W - 2}, from[2] = {1, W};
    for (int i = 0; i < 2; i++) {
        const int x = fold[i], f = from[i];
        out[x] += q[x] * (sm[f] + 2 * v[x] * syy[f] + t[x] * sxy[f]) * ninth;
    }
}

/* The loss of images b0..b1-1 of a batch: sums[b] = the sum of alpha (1 - SSIM) / 2 +
 * (1 - alpha) |tgt - recon| over the image's channels and pixels (SSIM over the 3 x 3 window
 * of the reflection-padded images), grad (B x H x W) = its derivative with respect to d times
 * scale. sign: one float per image. ring: 4 C W (recon) + 4 C W (slope) + 12 C W (SSIM's
 * gradients) + 9 W + 16 floats. */
void rl_photometric(const float *tgt, const float *src, const float *disp, const float *sign,
                    int C, int H, int W, float alpha, float scale, int b0, int b1, float *grad,
                    double *sums, float *ring)
{
    const int64_t plane = (int64_t)H * W, cw = (int64_t)C * W;
    float *recon = ring, *slope = ring + 4 * cw, *gs = ring + 8 * cw;
    float *buf = ring + 20 * cw, *terms = buf + 5 * (W + 2);
    const float gv = -0.5f * alpha * scale, l1 = (1.0f - alpha) * scale;
#define RECON(y, c) (recon + ((y) % 4) * cw + (int64_t)(c) * W)
#define SLOPE(y, c) (slope + ((y) % 4) * cw + (int64_t)(c) * W)
#define GRAD(y, c) (gs + (((y) % 4) * (int64_t)C + (c)) * 3 * W)
    for (int b = b0; b < b1; b++) {
        const float *t = tgt + (int64_t)b * C * plane, *s = src + (int64_t)b * C * plane;
        const float *d = disp + (int64_t)b * plane;
        float *out = grad + (int64_t)b * plane;
        double total = 0.0;
        for (int i = 0; i < H + 2; i++) {
            if (i < H)
                for (int c = 0; c < C; c++)
                    sample_row(s + c * plane + (int64_t)i * W, d + (int64_t)i * W, sign[b], W,
                               RECON(i, c), SLOPE(i, c));
            const int y = i - 1;
            if (y >= 0 && y < H) {
                const int ya = reflect_index(y - 1, H), yc = reflect_index(y + 1, H);
                for (int c = 0; c < C; c++) {
                    const float *tc = t + c * plane;
                    ssim_columns(tc + (int64_t)ya * W, tc + (int64_t)y * W, tc + (int64_t)yc * W,
                                 RECON(ya, c), RECON(y, c), RECON(yc, c), W, buf);
                    float *g = GRAD(y, c);
                    ssim_row(buf, tc + (int64_t)y * W, RECON(y, c), W, alpha, gv, g, g + W,
                             g + 2 * W, terms);
                    float row_total = 0.0f;  /* apart, so that ssim_row's loop vectorises */
                    for (int x = 0; x < W; x++) row_total += terms[x];
                    total += row_total;
                }
            }
            const int z = i - 2;
            if (z >= 0) {
                float *o = out + (int64_t)z * W;
                for (int x = 0; x < W; x++) o[x] = 0.0f;
                for (int c = 0; c < C; c++) {
                    /* the rows the padding copied: row 1 is row -1's, row H - 2 row H's */
                    const float *extra = z == 1 && z == H - 2 ? NULL
                                         : z == 1 ? GRAD(0, c) : z == H - 2 ? GRAD(H - 1, c)
                                         : NULL;
                    gradient_row(z > 0 ? GRAD(z - 1, c) : NULL, GRAD(z, c),
                                 z + 1 < H ? GRAD(z + 1, c) : NULL, extra,
                                 t + c * plane + (int64_t)z * W, RECON(z, c), SLOPE(z, c), W,
                                 l1, o, buf);
                    if (z == 1 && z == H - 2)  /* H = 3: both copies */
                        gradient_row(GRAD(0, c), GRAD(H - 1, c), NULL, NULL,
                                     t + c * plane + (int64_t)z * W, RECON(z, c), SLOPE(z, c),
                                     W, 0.0f, o, buf);
                }
            }
        }
        sums[b] = total;
    }
#undef RECON
#undef SLOPE
#undef GRAD
}

/* berHu (revlight.losses.berhu) of n predictions against their targets, valid where the
 * target is finite and > 0: c = c_ratio * the largest |pred - target| over the valid pixels
 * (all = 0) or over every pixel, a pixel without a target counting a target of 0 (all = 1),
 * at least 1e-6. Writes the mean over valid pixels of |e| (|e| <= c) or (e^2 + c^2) / (2c)
 * into out[0], the number of valid pixels into out[1], and the mean's gradient with respect
 * to pred into grad (0 where there is no target). terms: n floats. */
void rl_berhu(const float *restrict pred, const float *restrict target, int64_t n,
              float c_ratio, int all, float *restrict grad, double *out, float *restrict terms)
{
    /* the errors are >= 0, so their bit patterns order as they do: an integer maximum */
    int32_t largest = 0;
    int64_t count = 0;
    for (int64_t i = 0; i < n; i++) {
        const float t = target[i];
        const int valid = t > 0.0f && t <= 3.4028234663852886e38f;  /* false for NaN */
        count += valid;
        const float e = fabsf(pred[i] - (valid ? t : 0.0f));
        int32_t bits;
        memcpy(&bits, &e, sizeof bits);
        bits = (valid || all) ? bits : 0;
        largest = bits > largest ? bits : largest;
    }
    float top;
    memcpy(&top, &largest, sizeof top);
    float c = c_ratio * top;
    c = c < 1e-6f ? 1e-6f : c;
    const float inv = count > 0 ? 1.0f / (float)count : 0.0f, half = 1.0f / (2 * c);
    for (int64_t i = 0; i < n; i++) {
        const float t = target[i];
        const int valid = t > 0.0f && t <= 3.4028234663852886e38f;
        const float d = pred[i] - t, e = fabsf(d);
        const float sgn = d > 0.0f ? 1.0f : d < 0.0f ? -1.0f : 0.0f;
        const int near = e <= c;
        terms[i] = valid ? (near ? e : (e * e + c * c) * half) : 0.0f;
        grad[i] = valid ? (near ? sgn * inv : sgn * e / c * inv) : 0.0f;
    }
    double sums[4] = {0.0, 0.0, 0.0, 0.0};
    int64_t i = 0;
    for (; i + 4 <= n; i += 4)
        for (int k = 0; k < 4; k++) sums[k] += terms[i + k];
    for (; i < n; i++) sums[0] += terms[i];
    const double total = (sums[0] + sums[1]) + (sums[2] + sums[3]);
    out[0] = count > 0 ? total / (double)count : 0.0;
    out[1] = (double)count;
}

/* The authors' MCN smoothness (revlight.losses.edge_aware_smoothness_raw) of one B x 1 x H x W
 * disparity with the image's weights wx, wy (B x H x W: exp(-mean_c |g(image)|), 1 where
 * the gradient is not defined): the mean of |gx(d) wx + gy(d) wy| with gx(t) = t(x) -
 * t(x + 1) (0 in the last column), gy likewise down the rows. Writes the mean into out[0]
 * and its gradient with respect to d into grad. s: a 2 x W + W float buffer. */
void rl_smoothness_raw(const float *disp, const float *wxs, const float *wys, int B, int H,
                       int W, float *grad, double *out, float *s)
{
    const int64_t plane = (int64_t)H * W;
    const float inv = 1.0f / (float)((int64_t)B * plane);
    double total = 0.0;
    float *restrict sx = s, *restrict sy_prev = s + W, *restrict terms = s + 2 * W;
    for (int b = 0; b < B; b++) {
        for (int x = 0; x < W; x++) sy_prev[x] = 0.0f;
        for (int y = 0; y < H; y++) {
            const int64_t o = b * plane + (int64_t)y * W;
            const float *restrict d = disp + o, *restrict wx = wxs + o, *restrict wy = wys + o;
            const float *restrict below = y + 1 < H ? d + W : d;  /* gy = 0 in the last row */
            float *restrict g = grad + o;
            for (int x = 0; x < W; x++) {
                const float gx = x + 1 < W ? d[x] - d[x + 1 < W ? x + 1 : x] : 0.0f;
                const float gy = d[x] - below[x];
                const float v = gx * wx[x] + gy * wy[x];
                terms[x] = fabsf(v);
                const float sgn = (v > 0.0f ? 1.0f : v < 0.0f ? -1.0f : 0.0f) * inv;
                const float ax = x + 1 < W ? sgn * wx[x] : 0.0f;
                const float ay = y + 1 < H ? sgn * wy[x] : 0.0f;
                /* d v(x) / d d(x) = ax + ay; v(x - 1) and the row above take ax(x - 1), ay */
                g[x] = ax + ay - sy_prev[x];
                sx[x] = ax;
                sy_prev[x] = ay;
            }
            for (int x = 1; x < W; x++) g[x] -= sx[x - 1];
            float row_total = 0.0f;
            for (int x = 0; x < W; x++) row_total += terms[x];
            total += row_total;
        }
    }
    out[0] = total * inv;
}

/* ga += wa g, gb += wb g over C channels (two distinct columns). */
static void spread(const float *restrict g, float wa, float wb, int C, float *restrict ga,
                   float *restrict gb)
{
    for (int c = 0; c < C; c++) {
        ga[c] += wa * g[c];
        gb[c] += wb * g[c];
    }
}

/* The gradients of rl_warp_last for rows y0..y1-1 of one image, given the output's gradient
 * g (H x W x C): grad_features (H x W x C, zeroed here) receives (1 - w) g at column l and
 * w g at column l + 1, grad_offset (H x W) the sum over channels of g (f[l + 1] - f[l]); both
 * 0 where p is outside [0, W - 1]. A row's gradients stay in that row. */
void rl_warp_last_backward(const float *features, const float *offset, const float *g, int H,
                           int W, int C, int y0, int y1, float *grad_features,
                           float *grad_offset)
{
    const int top = W - 2 > 0 ? W - 2 : 0;
    for (int y = y0; y < y1; y++) {
        const float *row = features + (int64_t)y * W * C;
        float *grow = grad_features + (int64_t)y * W * C;
        for (int64_t k = 0; k < (int64_t)W * C; k++) grow[k] = 0.0f;
        for (int x = 0; x < W; x++) {
            int i, j;
            float w;
            if (!warp_taps((float)x + offset[(int64_t)y * W + x], W, top, &i, &j, &w)) {
                grad_offset[(int64_t)y * W + x] = 0.0f;
                continue;
            }
            const float *restrict a = row + (int64_t)i * C, *restrict b = row + (int64_t)j * C;
            const float *restrict gp = g + ((int64_t)y * W + x) * C;
            if (i != j) spread(gp, 1.0f - w, w, C, grow + (int64_t)i * C, grow + (int64_t)j * C);
            else for (int c = 0; c < C; c++) grow[(int64_t)i * C + c] += gp[c];
            float dot = 0.0f;
            for (int c = 0; c < C; c++) dot += gp[c] * (b[c] - a[c]);
            grad_offset[(int64_t)y * W + x] = dot;
        }
    }
}
