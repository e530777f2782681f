// prelude.glsl: helpers that generated shd shaders use, in float32 (GLSL 3.30, GLSL ES 3.00,
// WebGL2). Every function has the meaning of the op of the same name in lang/ops.py (the
// interpreter's definition) and of its twin in backend_c/prelude.h; keep the three in step.
// Accuracy against the double-precision definition: docs/backend_glsl.md#accuracy.

#define shd_inf uintBitsToFloat(0x7F800000u)
#define shd_nan uintBitsToFloat(0x7FC00000u)

// min(x, y) = y < x ? y : x, max(x, y) = x < y ? y : x: with a NaN operand the comparison
// decides, so a NaN x is the result. Compilers turn the comparison into a min instruction,
// which drops a NaN: the NaN test keeps it.
float shd_min(float x, float y) { return isnan(x) ? x : (y < x ? y : x); }
float shd_max(float x, float y) { return isnan(x) ? x : (x < y ? y : x); }
float shd_step(float e, float x) { return x < e ? 0.0 : 1.0; }
float shd_fract(float x) { return x - floor(x); }
float shd_mod(float x, float y) { return x - y * floor(x / y); }

// -1, 0 or 1; NaN stays NaN.
float shd_sign(float x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : (x == 0.0 ? 0.0 : x)); }

float shd_smoothstep(float e0, float e1, float x) {
    float width = e1 - e0;
    if (width == 0.0) return shd_step(e0, x);
    float t = shd_min(shd_max((x - e0) / width, 0.0), 1.0);
    return t * t * (3.0 - 2.0 * t);
}

bool shd_signbit(float x) { return floatBitsToUint(x) >= 0x80000000u; }

// pow as C99 and numpy define it where GLSL leaves pow undefined: x < 0 with an integer
// exponent, x == +-0, pow(1, y) = pow(x, 0) = pow(-1, +-inf) = 1.
float shd_pow(float x, float y) {
    if (y == 0.0 || x == 1.0) return 1.0;
    if (isnan(x) || isnan(y)) return shd_nan;
    bool odd = abs(y) < 16777216.0 && abs(mod(y, 2.0)) == 1.0;  // an odd integer
    if (x == 0.0) {
        float m = y > 0.0 ? 0.0 : shd_inf;
        return odd && shd_signbit(x) ? -m : m;
    }
    if (x > 0.0) return pow(x, y);
    if (isinf(y)) return -x == 1.0 ? 1.0 : ((-x < 1.0) == (y > 0.0) ? 0.0 : shd_inf);
    if (floor(y) != y) return shd_nan;  // a negative base, a non-integer exponent
    float r = isinf(x) ? (y > 0.0 ? shd_inf : 0.0) : pow(-x, y);
    return odd ? -r : r;
}

// atan(y, x), which GLSL leaves undefined at (0, 0): there numpy's signed-zero convention
// (+-0 for x = +0, +-pi for x = -0).
float shd_atan2(float y, float x) {
    if (x == 0.0 && y == 0.0) {
        float pi = 3.141592653589793;
        return shd_signbit(x) ? (shd_signbit(y) ? -pi : pi) : y;
    }
    if (isnan(x) || isnan(y)) return shd_nan;
    return atan(y, x);
}

// asin and acos through atan: the drivers' own are as coarse as 1e-4 (Mesa's polynomial),
// atan(x, sqrt((1 - x)(1 + x))) is as accurate as atan. NaN outside [-1, 1].
float shd_asin(float x) {
    if (!(abs(x) <= 1.0)) return shd_nan;
    return shd_atan2(x, sqrt((1.0 - x) * (1.0 + x)));
}

float shd_acos(float x) {
    if (!(abs(x) <= 1.0)) return shd_nan;
    return shd_atan2(sqrt((1.0 - x) * (1.0 + x)), x);
}

// erfc with a relative error below 1.2e-7 everywhere (a Chebyshev fit of erfc(z) exp(z^2),
// as in Numerical Recipes' erfcc); 0 beyond z = 10, where float underflows anyway.
float shd_erfc(float x) {
    float z = abs(x);
    float t = 1.0 / (1.0 + 0.5 * z);
    float p = -1.26551223 + t * (1.00002368 + t * (0.37409196 + t * (0.09678418 +
              t * (-0.18628806 + t * (0.27886807 + t * (-1.13520398 + t * (1.48851587 +
              t * (-0.82215223 + t * 0.17087277))))))));
    float r = t * exp(-z * z + p);
    return x >= 0.0 ? r : 2.0 - r;
}

// exp(x) - 1 without cancellation: the Taylor series to x^9 for |x| < 1/2 (truncation below
// 2e-9 relative), exp(x) - 1 elsewhere.
float shd_expm1(float x) {
    if (abs(x) >= 0.5) return exp(x) - 1.0;
    return x * (1.0 + x * (0.5 + x * (1.0 / 6.0 + x * (1.0 / 24.0 + x * (1.0 / 120.0 +
           x * (1.0 / 720.0 + x * (1.0 / 5040.0 + x * (1.0 / 40320.0 + x / 362880.0))))))));
}

// log(1 + x) without cancellation: 2 atanh(s), s = x / (2 + x), as a series for |x| < 1/2
// (|s| < 1/3: seven terms, truncation below 1e-8 relative), log(1 + x) elsewhere.
float shd_log1p(float x) {
    if (!(abs(x) < 0.5)) return log(1.0 + x);
    float s = x / (2.0 + x), s2 = s * s;
    return 2.0 * s * (1.0 + s2 * (1.0 / 3.0 + s2 * (1.0 / 5.0 + s2 * (1.0 / 7.0 +
           s2 * (1.0 / 9.0 + s2 * (1.0 / 11.0 + s2 / 13.0))))));
}

// A Monte-Carlo group's sample variance from sums about its first sample: clamped at 0; an
// infinite spread is inf, unless the mean is NaN too (shd_lang.interp.mc_moments).
float shd_mc_var(float v, float mean) {
    if (v >= 0.0) return v;
    if (v < 0.0) return 0.0;
    return isnan(mean) ? v : shd_inf;
}

// The sample patterns' per-point decorrelation hash (lang/rng.py's mix32).
uint shd_mix32(uint z) {
    z = (z ^ (z >> 16u)) * 0x7FEB352Du;
    z = (z ^ (z >> 15u)) * 0x846CA68Bu;
    return z ^ (z >> 16u);
}

// Gabor noise: the routine of lang/gabor.py. mode 0: the noise, 1: d/du, 2: d/dv, 3: the
// noise filtered by N(0, diag(vu, vv)). The cells' generator is a 32-bit LCG, exact in uint.
uint shd_lcg(uint s) {
    uint n = s * 3039177861u;
    return n == s ? n + 1u : n;
}

float shd_gabor_eval(float u, float v, float vu, float vv, int mode) {
    const float pi = 3.141592653589793;
    const float K = 1.0, A = 0.05, F0 = 0.05, PERIOD = 256.0;
    float radius = sqrt(-log(0.05) / pi) / A;
    float exp_neg_mean = exp(-64.0 / pi);
    float v0 = (64.0 * A * A / (3.0 * -log(0.05))) * (K * K / (4.0 * A * A)) *
               (1.0 + exp(-2.0 * pi * F0 * F0 / (A * A)));
    float norm = 1.0 / (3.0 * sqrt(v0));
    float sg2 = 1.0 / (2.0 * pi * A * A);
    float x = u / radius, y = v / radius;
    float ci = floor(x), cj = floor(y);
    float fx = x - ci, fy = y - cj;
    if (isnan(fx) || isinf(fx) || isnan(fy) || isinf(fy)) return 0.0;
    vu = shd_max(vu, 0.0);
    vv = shd_max(vv, 0.0);
    float ex = sg2 + vu, ey = sg2 + vv;
    float total = 0.0;
    for (int di = -1; di <= 1; ++di) {
        for (int dj = -1; dj <= 1; ++dj) {
            float sx = shd_mod(ci + float(di), PERIOD);
            float sy = shd_mod(cj + float(dj), PERIOD);
            uint state = shd_lcg(uint(sy * PERIOD + sx));
            float tau = float(state) / 4294967295.0;
            int count = 0;
            while (tau > exp_neg_mean) {
                ++count;
                state = shd_lcg(state);
                tau *= float(state) / 4294967295.0;
            }
            for (int j = 0; j < count; ++j) {
                state = shd_lcg(state); float xi_x = float(state) / 4294967295.0;
                state = shd_lcg(state); float xi_y = float(state) / 4294967295.0;
                state = shd_lcg(state); float w = 2.0 * (float(state) / 4294967295.0) - 1.0;
                state = shd_lcg(state); float om = 2.0 * pi * (float(state) / 4294967295.0);
                float cx = fx - float(di) - xi_x, cy = fy - float(dj) - xi_y;
                if (!(cx * cx + cy * cy < 1.0)) continue;
                float dx = radius * cx, dy = radius * cy;
                float c = cos(om), s = sin(om);
                if (mode == 3) {
                    float kx = 2.0 * pi * F0 * c, ky = 2.0 * pi * F0 * s;
                    float scale = K * sg2 / sqrt(ex * ey);
                    float damp = exp(-0.5 * (kx * kx * sg2 * vu / ex + ky * ky * sg2 * vv / ey));
                    float env = exp(-0.5 * (dx * dx / ex + dy * dy / ey));
                    float wave = cos(sg2 / ex * kx * dx + sg2 / ey * ky * dy);
                    total += w * (scale * damp * env * wave);
                    continue;
                }
                float phase = 2.0 * pi * F0 * (dx * c + dy * s);
                float env = K * exp(-pi * A * A * (dx * dx + dy * dy));
                if (mode == 0) {
                    total += w * (env * cos(phase));
                } else {
                    float d = mode == 1 ? dx : dy, k = mode == 1 ? c : s;
                    total += w * (env * (-2.0 * pi * A * A * d * cos(phase)
                                         - 2.0 * pi * F0 * k * sin(phase)));
                }
            }
        }
    }
    return total * norm;
}
