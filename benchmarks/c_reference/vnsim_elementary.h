/* vnsim's own elementary functions in C: a line-by-line port of src/vnsim/kernel/trig.py and
 * src/vnsim/kernel/explog.py (and the bit casts of src/vnsim/kernel/bits.py).
 *
 * Same operations in the same order, same constants, every np.where a `c ? a : b` (both sides
 * are pure, so evaluating only the chosen one gives the same value), float <-> int64 bit casts
 * by memcpy, and vnsim.kernel.fma.fma as C99's fma() (one rounding of a*b + c: a vfmadd
 * instruction where the target has one, e.g. -march=native, else the C library's correctly
 * rounded fma). With IEEE double arithmetic in round-to-nearest and no *other* fused
 * multiply-adds, every result equals the Python functions' to the bit (tests/test_c_elementary.py
 * checks it on ~1e5 arguments per function). So build with
 *
 *     cc -O2 -ffp-contract=off ...        (never -ffast-math; GCC contracts a*b+c into an FMA by
 *                                          default where the target has one, e.g. -march=native:
 *                                          only the explicit fma() calls may fuse)
 *
 * Only exact operations come from <math.h>: fabs, floor, copysign, fma (IEEE: one correctly
 * rounded or exact result everywhere), none of the C library's approximations.
 *
 * Functions (each as documented in the Python module it ports):
 *   vn_sincos(x, &s, &c), vn_sin(x), vn_cos(x), vn_arctan2(y, x)        (trig.py)
 *   vn_exp(x), vn_expm1(x), vn_log(x), vn_log1p(x), vn_power(x, y)       (explog.py)
 */
#ifndef VNSIM_ELEMENTARY_H
#define VNSIM_ELEMENTARY_H

#include <math.h>
#include <stdint.h>
#include <string.h>

/* ---- bits.py: the 64 bits of a double as an int64 and back ------------------------------------ */
static inline int64_t vn_float_bits(double x) {
    int64_t i;
    memcpy(&i, &x, sizeof i);
    return i;
}

static inline double vn_bits_float(int64_t i) {
    double x;
    memcpy(&x, &i, sizeof x);
    return x;
}

/* int64 shifts as NumPy does them: >> arithmetic, << on the two's-complement bits (no UB) */
static inline int64_t vn_shr(int64_t a, int s) {
    return a >= 0 ? (int64_t)((uint64_t)a >> s) : (int64_t) ~(~(uint64_t)a >> s);
}
static inline int64_t vn_shl(int64_t a, int s) { return (int64_t)((uint64_t)a << s); }

/* ================================ trig.py ================================================== */
#define VN_PIO2_1 1.5707963267948966
#define VN_PIO2_2 6.123233995736766e-17
#define VN_PIO2_3 -1.4973849048591698e-33
#define VN_TWO_OVER_PI 0.6366197723675814
#define VN_RINT 6755399441055744.0
#define VN_R_CLAMP 0.81

#define VN_S1 -1.66666666666666324348e-01
#define VN_S2 8.33333333332248946124e-03
#define VN_S3 -1.98412698298579493134e-04
#define VN_S4 2.75573137070700676789e-06
#define VN_S5 -2.50507602534068634195e-08
#define VN_S6 1.58969099521155010221e-10
#define VN_C1 4.16666666666666019037e-02
#define VN_C2 -1.38888888888741095749e-03
#define VN_C3 2.48015872894767294178e-05
#define VN_C4 -2.75573143513906633035e-07
#define VN_C5 2.08757232129817482790e-09
#define VN_C6 -1.13596475577881948265e-11

#define VN_T0 3.33333333333329318027e-01
#define VN_T1 -1.99999999998764832476e-01
#define VN_T2 1.42857142725034663711e-01
#define VN_T3 -1.11111104054623557880e-01
#define VN_T4 9.09088713343650656196e-02
#define VN_T5 -7.69187620504482999495e-02
#define VN_T6 6.66107313738753120669e-02
#define VN_T7 -5.83357013379057348645e-02
#define VN_T8 4.97687799461593236017e-02
#define VN_T9 -3.65315727442169155270e-02
#define VN_T10 1.62858201153657823623e-02

#define VN_ATAN_HALF_HI 0.4636476090008061
#define VN_ATAN_HALF_LO 2.2698777452961687e-17
#define VN_PIO4_HI 0.7853981633974483
#define VN_PIO4_LO 3.061616997868383e-17
#define VN_PIO2_HI 1.5707963267948966
#define VN_PIO2_LO 6.123233995736766e-17
#define VN_PI_HI 3.141592653589793
#define VN_PI_LO 1.2246467991473532e-16

static inline void vn_two_sum(double a, double b, double *s, double *e) {
    double ss = a + b;
    double bb = ss - a;
    *s = ss;
    *e = (a - (ss - bb)) + (b - bb);
}

/* _reduce_pio2: ax = k pi/2 + hi + lo for finite ax >= 0; *q_ holds k mod 4 in its two low bits */
static inline void vn_reduce_pio2(double ax, double *hi_, double *lo_, int64_t *q_) {
    double m = fma(ax, VN_TWO_OVER_PI, VN_RINT);
    double k = m - VN_RINT;
    double r1 = fma(-k, VN_PIO2_1, ax);
    double p2 = k * VN_PIO2_2;
    double e2 = fma(k, VN_PIO2_2, -p2);
    double s, t;
    vn_two_sum(r1, -p2, &s, &t);
    double lo = fma(-k, VN_PIO2_3, t - e2);
    double hi = s + lo;
    lo = lo - (hi - s);
    int big = fabs(hi) > VN_R_CLAMP;
    hi = big ? (hi > 0.0 ? VN_R_CLAMP : -VN_R_CLAMP) : hi;
    lo = big ? 0.0 : lo;
    *hi_ = hi;
    *lo_ = lo;
    *q_ = vn_float_bits(m);
}

static inline double vn_kernel_sin(double x, double y, double z, double ze) {
    double v = z * x;
    double ve = fma(ze, x, fma(z, x, -v));
    double r = fma(z, fma(z, fma(z, fma(z, VN_S6, VN_S5), VN_S4), VN_S3), VN_S2);
    return x - fma(-v, VN_S1, fma(z, fma(-v, r, 0.5 * y), fma(-ve, VN_S1, -y)));
}

static inline double vn_kernel_cos(double x, double y, double z, double ze) {
    double p = fma(z, fma(z, fma(z, fma(z, fma(z, VN_C6, VN_C5), VN_C4), VN_C3), VN_C2), VN_C1);
    double hz = 0.5 * z;
    double w = 1.0 - hz;
    return w + (((1.0 - w) - hz) + fma(z * z, p, -fma(x, y, 0.5 * ze)));
}

static inline void vn_sincos(double x, double *s_out, double *c_out) {
    double ax = fabs(x);
    int finite = ax < INFINITY;
    double xs = finite ? ax : 0.0;
    double hi, lo;
    int64_t q;
    vn_reduce_pio2(xs, &hi, &lo, &q);
    double z = hi * hi;
    double ze = fma(hi, hi, -z);
    double s = vn_kernel_sin(hi, lo, z, ze);
    double c = vn_kernel_cos(hi, lo, z, ze);
    int odd = (q & 1) == 1;
    double sv = odd ? c : s;
    sv = (q & 2) == 2 ? -sv : sv;
    double cv = odd ? s : c;
    cv = ((q + 1) & 2) == 2 ? -cv : cv;
    sv = vn_float_bits(x) < 0 ? -sv : sv;
    *s_out = finite ? sv : NAN;
    *c_out = finite ? cv : NAN;
}

static inline double vn_sin(double x) {
    double s, c;
    vn_sincos(x, &s, &c);
    return s;
}

static inline double vn_cos(double x) {
    double s, c;
    vn_sincos(x, &s, &c);
    return c;
}

static inline double vn_arctan2(double y, double x) {
    double ax = fabs(x);
    double ay = fabs(y);
    int isnan_ = (ax != ax) | (ay != ay);
    int swap = ay > ax;
    double n = swap ? ax : ay;
    double d = swap ? ay : ax;
    int good = (d > 0.0) & (d < INFINITY) & (n == n);
    n = good ? n : (n == INFINITY ? 1.0 : 0.0);
    d = good ? d : 1.0;

    double q0 = n / d;
    double c = q0 < 0.4375 ? 0.0 : (q0 < 0.6875 ? 0.5 : 1.0);
    double sc = d > 0x1p600 ? 0x1p-700 : (d < 0x1p-300 ? 0x1p600 : 1.0);
    double ns = n * sc;
    double ds = d * sc;
    double num = ns - c * ds;
    double den, den_lo;
    vn_two_sum(ds, c * ns, &den, &den_lo);
    double u = num / den;
    double u_lo = fma(-u, den_lo, fma(-u, den, num)) / den;
    int tiny = q0 < 0x1p-27;
    u = tiny ? q0 : u;
    u_lo = tiny ? 0.0 : u_lo;

    double z = u * u;
    double w = z * z;
    double s1 = z * fma(w, fma(w, fma(w, fma(w, fma(w, VN_T10, VN_T8), VN_T6), VN_T4), VN_T2), VN_T0);
    double s2 = w * fma(w, fma(w, fma(w, fma(w, VN_T9, VN_T7), VN_T5), VN_T3), VN_T1);
    double tail = fma(-u, s1 + s2, u_lo * fma(-z, 1.0 - z, 1.0));

    int xneg = copysign(1.0, x) < 0.0;
    double sigma = (swap == xneg) ? 1.0 : -1.0;
    double a_hi = swap ? VN_PIO2_HI : (xneg ? VN_PI_HI : 0.0);
    double a_lo = swap ? VN_PIO2_LO : (xneg ? VN_PI_LO : 0.0);
    double c_hi = c == 0.0 ? 0.0 : (c == 0.5 ? VN_ATAN_HALF_HI : VN_PIO4_HI);
    double c_lo = c == 0.0 ? 0.0 : (c == 0.5 ? VN_ATAN_HALF_LO : VN_PIO4_LO);
    double k_hi, k_e, t_hi, t_e;
    vn_two_sum(a_hi, sigma * c_hi, &k_hi, &k_e);
    double k_lo = k_e + (a_lo + sigma * c_lo);
    vn_two_sum(k_hi, sigma * u, &t_hi, &t_e);
    double angle = t_hi + (k_lo + t_e + sigma * tail);
    return isnan_ ? NAN : copysign(angle, y);
}

/* ================================ explog.py ================================================ */
#define VN_MAGIC 6755399441055744.0
#define VN_MAGIC_BITS INT64_C(4843621399236968448)
#define VN_HIGH INT64_C(-4294967296)
#define VN_LOW INT64_C(4294967295)
#define VN_MANT INT64_C(4503599627370495)
#define VN_TINY 2.2250738585072014e-308
#define VN_TWO54 18014398509481984.0
#define VN_TWO53 9007199254740992.0

#define VN_INVLN2 1.44269504088896338700e+00
#define VN_LN2HI 6.93147180369123816490e-01
#define VN_LN2LO 1.90821492927058770002e-10

#define VN_LG1 6.666666666666735130e-01
#define VN_LG2 3.999999999940941908e-01
#define VN_LG3 2.857142874366239149e-01
#define VN_LG4 2.222219843214978396e-01
#define VN_LG5 1.818357216161805012e-01
#define VN_LG6 1.531383769920937332e-01
#define VN_LG7 1.479819860511658591e-01

#define VN_Q1 -3.33333333333331316428e-02
#define VN_Q2 1.58730158725481460165e-03
#define VN_Q3 -7.93650757867487942473e-05
#define VN_Q4 4.00821782732936239552e-06
#define VN_Q5 -2.01099218183624371326e-07

#define VN_L1 5.99999999999994648725e-01
#define VN_L2 4.28571428578550184252e-01
#define VN_L3 3.33333329818377432918e-01
#define VN_L4 2.72728123808534006489e-01
#define VN_L5 2.30660745775561754067e-01
#define VN_L6 2.06975017800338417784e-01
#define VN_LG2F 6.93147180559945286227e-01
#define VN_LG2F_T 2.3190468138462996e-17
#define VN_CP 9.61796693925975554329e-01
#define VN_CP_H 9.61796700954437255859e-01
#define VN_CP_L -7.02846165095275826516e-09
#define VN_DP_H 5.84962487220764160156e-01
#define VN_DP_L 1.35003920212974897128e-08
#define VN_Y_HUGE 1.8446744073709552e19

/* _rint: (rint(t), int64(rint(t))) for |t| < 2**51 */
static inline double vn_rint(double t, int64_t *k) {
    double m = t + VN_MAGIC;
    *k = vn_float_bits(m) - VN_MAGIC_BITS;
    return m - VN_MAGIC;
}

static inline double vn_to_float(int64_t k) { return vn_bits_float(k + VN_MAGIC_BITS) - VN_MAGIC; }

static inline double vn_high(double x) { return vn_bits_float(vn_float_bits(x) & VN_HIGH); }

static inline double vn_ldexp(double y, int64_t k) {
    int over = k + (vn_shr(vn_float_bits(y), 52) - 1023) >= 1024;
    int64_t ks = over ? 0 : k;
    int64_t k1 = vn_shr(ks, 1);
    double r = y * vn_bits_float(vn_shl(k1 + 1023, 52)) * vn_bits_float(vn_shl(ks - k1 + 1023, 52));
    return over ? INFINITY : r;
}

/* _ldexp_dd: (s + t) * 2**k for a double-double s + t in [0.5, 2), |k| <= 1100, rounded once */
static inline double vn_ldexp_dd(double s, double t, int64_t k) {
    double y = s + t;
    int sub = k + (vn_shr(vn_float_bits(y), 52) - 1023) < -1022;
    double sc = vn_bits_float(vn_shl((sub ? k + 1022 : 0) + 1023, 52));
    double ys = s * sc;
    double h = 1.0 + ys;
    double v = vn_bits_float(vn_float_bits(h + (((1.0 - h) + ys) + t * sc)) - INT64_C(4607182418800017408));
    double nv = vn_ldexp(y, sub ? 0 : k);
    return sub ? v : nv;
}

/* _expm1_kernel: e**(r + c) - 1 = p + small as a double-double, for |r| <= 0.35 and a tiny c */
static inline double vn_expm1_kernel(double r, double c, double *small) {
    double hfx = 0.5 * r;
    double hxs = r * hfx;
    double hl = fma(r, hfx, -hxs);
    double r1 = fma(hxs, fma(hxs, fma(hxs, fma(hxs, fma(hxs, VN_Q5, VN_Q4), VN_Q3), VN_Q2), VN_Q1), 1.0);
    double t = fma(-r1, hfx, 3.0);
    double e = hxs * ((r1 - t) / fma(-r, t, 6.0));
    double p = r + hxs;
    *small = ((r - p) + hxs) + fma(c, 1.0 + p, fma(-r, e, hl));
    return p;
}

static inline double vn_exp(double x) {
    double xs = x > 709.8 ? 709.8 : (x < -745.2 ? -745.2 : x);
    xs = xs == xs ? xs : 0.0;
    int64_t k;
    double kf = vn_rint(xs * VN_INVLN2, &k);
    double hi = fma(-kf, VN_LN2HI, xs);
    double r = fma(-kf, VN_LN2LO, hi);
    double small;
    double p = vn_expm1_kernel(r, fma(-kf, VN_LN2LO, hi - r), &small);
    double s = 1.0 + p;
    double res = vn_ldexp_dd(s, ((1.0 - s) + p) + small, k);
    return x == x ? res : x;
}

static inline double vn_expm1(double x) {
    double xs = x > 709.8 ? 709.8 : (x < -40.0 ? -40.0 : x);
    xs = xs == xs ? xs : 0.0;
    int64_t k;
    double kf = vn_rint(xs * VN_INVLN2, &k);
    double hi = fma(-kf, VN_LN2HI, xs);
    double r = fma(-kf, VN_LN2LO, hi);
    double c = fma(-kf, VN_LN2LO, hi - r);
    double small;
    double p = vn_expm1_kernel(r, c, &small);
    double two_k = vn_bits_float(vn_shl((k > 56 ? 0 : k) + 1023, 52));
    double a = two_k - 1.0;
    double bb = a - two_k;
    double ae = (two_k - (a - bb)) + (-1.0 - bb);
    double b = two_k * p;
    double sm = a + b;
    double se = (a - sm) + b;
    double res = sm + (se + (ae + two_k * small));
    double s = 1.0 + p;
    double res_far = vn_ldexp_dd(s, ((1.0 - s) + p) + small, k) - 1.0;
    res = k > 56 ? res_far : res;
    res = fabs(x) < 5.551115123125783e-17 ? x : res;
    return x == x ? res : x;
}

static inline double vn_log_kernel(double f, int64_t k, double c) {
    double dk = vn_to_float(k);
    double s = f / (2.0 + f);
    double z = s * s;
    double R = z * fma(z, fma(z, fma(z, fma(z, fma(z, fma(z, VN_LG7, VN_LG6), VN_LG5), VN_LG4), VN_LG3), VN_LG2),
                       VN_LG1);
    double hf = 0.5 * f;
    double hh = hf * f;
    double hl = fma(hf, f, -hh);
    double p = f - hh;
    double pe = (f - p) - hh;
    double corr = fma(s, (hh + hl) + R, -hl);
    double a = dk * VN_LN2HI;
    double sm = a + p;
    double se = (a - sm) + p;
    return sm + (se + ((pe + corr) + fma(dk, VN_LN2LO, c)));
}

static inline int64_t vn_split_sqrt2(int64_t b, int64_t *mb) {
    int64_t mant = b & VN_MANT;
    int up = mant >= INT64_C(1865452045155277);
    int64_t k = vn_shr(b, 52) - 1023 + (up ? 1 : 0);
    *mb = mant | (up ? INT64_C(4602678819172646912) : INT64_C(4607182418800017408));
    return k;
}

static inline double vn_log(double x) {
    int ok = (x > 0.0) & (x < INFINITY);
    double xs = ok ? x : 1.0;
    int sub = xs < VN_TINY;
    xs = xs * (sub ? VN_TWO54 : 1.0);
    int64_t mb;
    int64_t k = vn_split_sqrt2(vn_float_bits(xs), &mb);
    k = k - (sub ? 54 : 0);
    double res = vn_log_kernel(vn_bits_float(mb) - 1.0, k, 0.0);
    res = x == 0.0 ? -INFINITY : (x < 0.0 ? NAN : res);
    return x == INFINITY ? x : (x == x ? res : x);
}

static inline double vn_log1p(double x) {
    int ok = (x > -1.0) & (x < INFINITY);
    double xs = ok ? x : 0.0;
    double u = 1.0 + xs;
    int64_t mb;
    int64_t k = vn_split_sqrt2(vn_float_bits(u), &mb);
    double c = (u >= 2.0 ? 1.0 - (u - xs) : xs - (u - 1.0)) / u;
    int near = k == 0;
    double f = near ? xs : vn_bits_float(mb) - 1.0;
    double res = vn_log_kernel(f, k, near ? 0.0 : c);
    res = fabs(x) < 5.551115123125783e-17 ? x : res;
    res = x == -1.0 ? -INFINITY : (x < -1.0 ? NAN : res);
    return x == INFINITY ? x : (x == x ? res : x);
}

static inline void vn_log2_dd(double ax, double *t1_, double *t2_) {
    int sub = ax < VN_TINY;
    ax = ax * (sub ? VN_TWO53 : 1.0);
    int64_t b = vn_float_bits(ax);
    int64_t ix = vn_shr(b, 32);
    int64_t n = (vn_shr(ix, 20)) - 1023 - (sub ? 53 : 0);
    int64_t j = ix & 1048575;
    int mid = (j > 235662) & (j < 767610);
    int big = j >= 767610;
    n = n + (big ? 1 : 0);
    ix = j | (big ? 1071644672 : 1072693248);
    ax = vn_bits_float(vn_shl(ix, 32) | (b & VN_LOW));
    double bp = mid ? 1.5 : 1.0;
    double dp_h = mid ? VN_DP_H : 0.0;
    double dp_l = mid ? VN_DP_L : 0.0;
    double u = ax - bp;
    double v = 1.0 / (ax + bp);
    double ss = u * v;
    double s_h = vn_high(ss);
    double t_h = vn_bits_float(vn_shl((vn_shr(ix, 1) | 536870912) + 524288 + (mid ? 262144 : 0), 32));
    double t_l = ax - (t_h - bp);
    double s_l = v * ((u - s_h * t_h) - s_h * t_l);
    double s2 = ss * ss;
    double r = s2 * s2 * fma(s2, fma(s2, fma(s2, fma(s2, fma(s2, VN_L6, VN_L5), VN_L4), VN_L3), VN_L2), VN_L1);
    r = r + s_l * (s_h + ss);
    s2 = s_h * s_h;
    t_h = vn_high(3.0 + s2 + r);
    t_l = r - ((t_h - 3.0) - s2);
    u = s_h * t_h;
    v = s_l * t_h + t_l * ss;
    double p_h = vn_high(u + v);
    double p_l = v - (p_h - u);
    double z_h = VN_CP_H * p_h;
    double z_l = VN_CP_L * p_h + p_l * VN_CP + dp_l;
    double t = vn_to_float(n);
    double t1 = vn_high(((z_h + z_l) + dp_h) + t);
    double t2 = z_l - (((t1 - t) - dp_h) - z_h);
    *t1_ = t1;
    *t2_ = t2;
}

static inline double vn_exp2_dd(double p_h, double p_l) {
    int64_t n;
    double nf = vn_rint(p_h + p_l, &n);
    double t, te;
    vn_two_sum(p_h - nf, p_l, &t, &te);
    double z = t * VN_LG2F;
    double w = fma(t, VN_LG2F, -z) + fma(t, VN_LG2F_T, te * VN_LG2F);
    double small;
    double q = vn_expm1_kernel(z, w, &small);
    double s = 1.0 + q;
    return vn_ldexp_dd(s, ((1.0 - s) + q) + small, n);
}

static inline double vn_power(double x, double y) {
    double ax0 = fabs(x);
    double ay = fabs(y);
    int y_int = floor(y) == y;
    int y_odd = y_int & (floor(y * 0.5) != y * 0.5);
    int neg = vn_float_bits(x) < 0;
    int finite_x = (ax0 > 0.0) & (ax0 < INFINITY);
    double ys = ay < VN_Y_HUGE ? y : (y > 0.0 ? VN_Y_HUGE : -VN_Y_HUGE);
    double t1, t2;
    vn_log2_dd(finite_x ? ax0 : 1.0, &t1, &t2);
    double p_h = ys * t1;
    double p_l = fma(ys, t2, fma(ys, t1, -p_h));
    double z = p_l + p_h;
    int huge = z > 1100.0;
    int tiny = z < -1100.0;
    int keep = (z <= 1100.0) & (z >= -1100.0);
    double mag = vn_exp2_dd(keep ? p_h : 0.0, keep ? p_l : 0.0);
    mag = huge ? INFINITY : (tiny ? 0.0 : mag);
    double zero_inf = ((y < 0.0) == (ax0 == 0.0)) ? INFINITY : 0.0;
    mag = finite_x ? mag : zero_inf;
    double res = (neg & y_odd) ? -mag : mag;
    res = (neg & (floor(y) != y) & finite_x) ? NAN : res;
    double y_inf = ax0 == 1.0 ? 1.0 : (((ax0 > 1.0) == (y > 0.0)) ? INFINITY : 0.0);
    res = ay == INFINITY ? y_inf : res;
    res = y != y ? y : res;
    res = x != x ? x : res;
    return ((x == 1.0) | (y == 0.0)) ? 1.0 : res;
}

#endif /* VNSIM_ELEMENTARY_H */
