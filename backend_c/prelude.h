/* prelude.h: helpers that generated shd programs use. A real C11 header, compiled on its
 * own in the tests. Every function here has the meaning of the op of the same name in
 * lang/ops.py (the interpreter's numpy definition); keep the two in step. */
#ifndef SHD_PRELUDE_H
#define SHD_PRELUDE_H

#include <math.h>
#include <stdint.h>

#if defined(_WIN32)
#define SHD_EXPORT __declspec(dllexport)
#else
#define SHD_EXPORT __attribute__((visibility("default")))
#endif

/* GLSL's definitions: with a NaN operand the comparison decides. */
static inline double shd_min(double x, double y) { return y < x ? y : x; }
static inline double shd_max(double x, double y) { return x < y ? y : x; }
static inline double shd_step(double e, double x) { return x < e ? 0.0 : 1.0; }
static inline double shd_fract(double x) { return x - floor(x); }
static inline double shd_mod(double x, double y) { return x - y * floor(x / y); }

/* -1, 0 or 1; NaN stays NaN and -0 becomes +0, as numpy's sign does. */
static inline double shd_sign(double x) {
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : (x == 0.0 ? 0.0 : x));
}

static inline double shd_smoothstep(double e0, double e1, double x) {
    double width = e1 - e0;
    if (width == 0.0) return shd_step(e0, x);
    double t = shd_min(shd_max((x - e0) / width, 0.0), 1.0);
    return t * t * (3.0 - 2.0 * t);
}

/* A Monte-Carlo group's sample variance from sums about its first sample (v = E[d^2] -
 * E[d]^2): clamped at 0; an infinite spread (inf - inf) is inf, unless the mean is NaN too.
 * The same as shd_lang.interp.mc_moments. */
static inline double shd_mc_var(double v, double mean) {
    if (v >= 0.0) return v;
    if (v < 0.0) return 0.0;
    return isnan(mean) ? v : INFINITY;
}

/* Counter-based normals for Monte-Carlo groups: the same stream as lang/rng.py. */
static inline uint64_t shd_mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

/* The sample patterns' per-point decorrelation hash: the same as lang/rng.py's mix32 and
 * the GLSL prelude's (32-bit, so that GLSL ES computes it too). */
static inline uint32_t shd_mix32(uint32_t z) {
    z = (z ^ (z >> 16)) * UINT32_C(0x7FEB352D);
    z = (z ^ (z >> 15)) * UINT32_C(0x846CA68B);
    return z ^ (z >> 16);
}

static inline double shd_normal(uint64_t stream, uint64_t point, uint64_t sample,
                                uint64_t samples) {
    uint64_t h1 = shd_mix64((point * samples + sample) ^ stream);
    uint64_t h2 = shd_mix64(h1 ^ UINT64_C(0x9E3779B97F4A7C15));
    double u1 = ((double)(h1 >> 11) + 0.5) * (1.0 / 9007199254740992.0);
    double u2 = (double)(h2 >> 11) * (1.0 / 9007199254740992.0);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * 3.141592653589793 * u2);
}

/* Gabor noise: the same routine as lang/gabor.py (docs/benchmark.md#the-seven-shaders). mode 0: the noise,
 * 1: d/du, 2: d/dv, 3: the noise filtered by N(0, diag(vu, vv)). */
#define SHD_GABOR_K 1.0
#define SHD_GABOR_A 0.05
#define SHD_GABOR_F0 0.05
#define SHD_GABOR_PERIOD 256.0

static inline uint64_t shd_lcg(uint64_t s) {
    uint64_t n = (s * UINT64_C(3039177861)) & UINT64_C(0xFFFFFFFF);
    return n == s ? ((n + 1) & UINT64_C(0xFFFFFFFF)) : n;
}

static inline double shd_pymod(double a, double b) {
    double r = fmod(a, b);
    if (r != 0.0 && ((b < 0.0) != (r < 0.0))) r += b;
    return r;
}

static inline double shd_gabor_eval(double u, double v, double vu, double vv, int mode) {
    const double pi = 3.141592653589793;
    const double radius = sqrt(-log(0.05) / pi) / SHD_GABOR_A;
    const double mean_count = 64.0 / pi;
    const double exp_neg_mean = exp(-mean_count);
    const double v0 = (64.0 * SHD_GABOR_A * SHD_GABOR_A / (3.0 * -log(0.05))) *
                      (SHD_GABOR_K * SHD_GABOR_K / (4.0 * SHD_GABOR_A * SHD_GABOR_A)) *
                      (1.0 + exp(-2.0 * pi * SHD_GABOR_F0 * SHD_GABOR_F0 /
                                 (SHD_GABOR_A * SHD_GABOR_A)));
    const double norm = 1.0 / (3.0 * sqrt(v0));
    const double sg2 = 1.0 / (2.0 * pi * SHD_GABOR_A * SHD_GABOR_A);
    double x = u / radius, y = v / radius;
    double ci = floor(x), cj = floor(y);
    double fx = x - ci, fy = y - cj;
    if (!(isfinite(fx) && isfinite(fy))) return 0.0;
    vu = shd_max(vu, 0.0);
    vv = shd_max(vv, 0.0);
    double ex = sg2 + vu, ey = sg2 + vv;
    double total = 0.0;
    for (int di = -1; di <= 1; ++di) {
        for (int dj = -1; dj <= 1; ++dj) {
            double sx = shd_pymod(ci + di, SHD_GABOR_PERIOD);
            double sy = shd_pymod(cj + dj, SHD_GABOR_PERIOD);
            uint64_t state = (uint64_t)(sy * SHD_GABOR_PERIOD + sx);
            state = shd_lcg(state);
            double tau = (double)state / 4294967295.0;
            int count = 0;
            while (tau > exp_neg_mean) {
                ++count;
                state = shd_lcg(state);
                tau *= (double)state / 4294967295.0;
            }
            for (int j = 0; j < count; ++j) {
                state = shd_lcg(state); double xi_x = (double)state / 4294967295.0;
                state = shd_lcg(state); double xi_y = (double)state / 4294967295.0;
                state = shd_lcg(state); double w = 2.0 * ((double)state / 4294967295.0) - 1.0;
                state = shd_lcg(state); double om = 2.0 * pi * ((double)state / 4294967295.0);
                double cx = fx - di - xi_x, cy = fy - dj - xi_y;
                if (!(cx * cx + cy * cy < 1.0)) continue;
                double dx = radius * cx, dy = radius * cy;
                double c = cos(om), s = sin(om);
                if (mode == 3) {
                    double kx = 2.0 * pi * SHD_GABOR_F0 * c, ky = 2.0 * pi * SHD_GABOR_F0 * s;
                    double scale = SHD_GABOR_K * sg2 / sqrt(ex * ey);
                    double damp = exp(-0.5 * (kx * kx * sg2 * vu / ex + ky * ky * sg2 * vv / ey));
                    double env = exp(-0.5 * (dx * dx / ex + dy * dy / ey));
                    double wave = cos(sg2 / ex * kx * dx + sg2 / ey * ky * dy);
                    total += w * (scale * damp * env * wave);
                    continue;
                }
                double phase = 2.0 * pi * SHD_GABOR_F0 * (dx * c + dy * s);
                double env = SHD_GABOR_K * exp(-pi * SHD_GABOR_A * SHD_GABOR_A * (dx * dx + dy * dy));
                if (mode == 0) {
                    total += w * (env * cos(phase));
                } else {
                    double d = mode == 1 ? dx : dy, k = mode == 1 ? c : s;
                    total += w * (env * (-2.0 * pi * SHD_GABOR_A * SHD_GABOR_A * d * cos(phase)
                                         - 2.0 * pi * SHD_GABOR_F0 * k * sin(phase)));
                }
            }
        }
    }
    return total * norm;
}

#endif
