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

/* Counter-based normals for Monte-Carlo groups: the same stream as lang/rng.py. */
static inline uint64_t shd_mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

static inline double shd_normal(uint64_t stream, uint64_t point, uint64_t sample,
                                uint64_t samples) {
    uint64_t h1 = shd_mix64((point * samples + sample) ^ stream);
    uint64_t h2 = shd_mix64(h1 ^ UINT64_C(0x9E3779B97F4A7C15));
    double u1 = ((double)(h1 >> 11) + 0.5) * (1.0 / 9007199254740992.0);
    double u2 = (double)(h2 >> 11) * (1.0 / 9007199254740992.0);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * 3.141592653589793 * u2);
}

#endif
