/* Scalar C reference of the fig:states ST-markov and ET schemes (scenarios/paper/states.toml).
 *
 * What a C programmer would write for these schemes, one path at a time, with the C
 * library's sin/cos/exp/expm1/log1p/pow: the same operations, in the same order, as
 * vnsim's block math and SPEC 4 sequence (src/vnsim/engine/semantics.py and the blocks it
 * binds), so that its results equal the Python engines' to round-off. Built with
 * -DVNSIM_OWN_MATH (and -ffp-contract=off) it calls vnsim's own elementary functions instead
 * (vnsim_elementary.h, the C port of vnsim.kernel.trig/explog, which both engines bind), and
 * then its results equal the engines' to the bit:
 *
 *   - alpha-L model, eq:closed-loop with g_v(L) = kv L, g_w(alpha) = kw alpha, no disturbance
 *     (vnsim/dynamics/alpha_l.py), predictor eq:pre_alpha;
 *   - classical RK4 on the 1 ms grid, with exact partial steps to transmission times
 *     (semantics.rk4_step, the loop of engine/fast.py);
 *   - Gilbert-Elliott channel, "prefix" reception, slot evolution over the gap by the
 *     closed-form n-step transition, one chain step per packet, frozen outside the antenna
 *     range (vnsim/channel/gilbert_elliott.py, channel/base.py deliver);
 *   - box quantizer, R-bit refinement, U+ = max(2^-R U, U_min), growth e^{L_e tau} U
 *     (vnsim/codec/quantizer.py box_update, grow);
 *   - scheme=ST-markov: self-triggered (TI) with the exact G = E[2^-R] of the chain at
 *     stationarity, T_floor (vnsim/triggers/self_triggered.py);
 *   - scheme=ET: event-triggered, |e|_inf > sigma |xbar|_inf on the dt grid (e = alpha - alpha_hat,
 *     xbar = (L - Ld, alpha - alphad)), checked after the grid point's failure rules and booking,
 *     not at the last grid point; a transmission at t = 0 (vnsim/triggers/event_triggered.py,
 *     the grid test of engine/fast.py and engine/reference.py);
 *   - SplitMix64 counter-based draws (seed, path, stream, counter) exactly as
 *     vnsim/engine/rng.py;
 *   - per path what the fast engine books per step and per transmission: failure rules,
 *     trapezoid tracking error, envelopes, the stability norm, transmission statistics
 *     (vnsim/metrics.py book_transmission, book_norm); no sample-path trajectories.
 *
 * Build: cc -O2 -o states_st_markov states_st_markov.c -lm (benchmarks/bench.py does this);
 *        cc -O2 -ffp-contract=off -DVNSIM_OWN_MATH -o states_own states_st_markov.c -lm (bitwise equal
 *        to the engines; only floor, fabs, sqrt, ldexp, fmax, whose results IEEE fixes, come from libm).
 * Usage: states_st_markov [key=value ...]
 *   scheme=ST-markov|ET  the trigger (default ST-markov; ET reads sigma=, default 0.1591)
 *   first=P0 paths=N   paths P0 .. P0+N-1 (default 0, 100)
 *   repeat=K           simulate the paths K times, report the best wall time (default 1)
 *   log=P              also print path P's transmissions ("tx P t R U_before saturated", hex floats)
 *   log=all            print every path's transmissions so, during the first repeat
 *   and any constant below by name (decimal or C99 hex float, e.g. c=0x1.ab...p+1); the
 *   defaults are states.toml's, bench.py passes the loaded scenario's values in hex.
 * Output: one line per path "path n_tx failed fail_code fail_time err_L err_alpha L_end alpha_end
 *   R0..R4 sat", the tracking-error integrals (int |x_i - x_i^d| dt) in %.17g; then
 *   "wall_s <best wall time of the simulation loop>", "cpu_s <best CPU time of it>" and a
 *   checksum of the envelopes.
 */

#define _DEFAULT_SOURCE
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define PACKETS_MAX 16
#define TIME_EPS 1e-12
#define RATE_BIN 0.1
#define BOOK_EPS 1e-9
#define HALF_PI 1.5707963267948966 /* float(np.pi / 2) */

/* ---- elementary functions: the C library's, or vnsim's own (bitwise equal to the engines) ---- */
#ifdef VNSIM_OWN_MATH
#include "vnsim_elementary.h"
#define COS vn_cos
#define EXP vn_exp
#define EXPM1 vn_expm1
#define LOG1P vn_log1p
#define POW vn_power
#else
#define COS cos
#define EXP exp
#define EXPM1 expm1
#define LOG1P log1p
#define POW pow
#endif

/* ---- constants (states.toml defaults; bench.py overrides each with the loaded value) ---- */
static double seed = 1, n_steps = 10000, dt = 0.001, horizon = 10.0, lost_link_s = 1.0;
static double n_rate = 100, U0 = 1.5707963267948966, L_e_box = 3.0, L_w = 1.0, M = 0.0, stab_m = 100;
static double Ld = 4.0, alphad = 0.3490658503988659, K_L = 1.0, K_alpha = 1.0, kv = 0.8, kw = 2.2;
static double power = 8.0, packets = 4, slot = 0.001, U_min = 1e-9;
static double L_e = 3.0, rho = 1.0, c = 3.33717, T_floor = 0.001, sigma = 0.1591;
static int scheme_et = 0; /* scheme=ET */
static double L0 = 15.0, alpha0 = -0.5235987755982988, w_L = 1.0, w_alpha = 1.0;

static struct { const char *name; double *v; } KEYS[] = {
    {"seed", &seed}, {"n_steps", &n_steps}, {"dt", &dt}, {"horizon", &horizon},
    {"lost_link_s", &lost_link_s}, {"n_rate", &n_rate}, {"U0", &U0}, {"L_e_box", &L_e_box},
    {"L_w", &L_w}, {"M", &M}, {"stab_m", &stab_m}, {"Ld", &Ld}, {"alphad", &alphad},
    {"K_L", &K_L}, {"K_alpha", &K_alpha}, {"kv", &kv}, {"kw", &kw}, {"power", &power},
    {"packets", &packets}, {"slot", &slot}, {"U_min", &U_min}, {"L_e", &L_e}, {"rho", &rho},
    {"c", &c}, {"T_floor", &T_floor}, {"L0", &L0}, {"alpha0", &alpha0}, {"w_L", &w_L},
    {"w_alpha", &w_alpha}, {"sigma", &sigma},
};

/* ---- draws: vnsim/engine/rng.py ---------------------------------------------------------------- */
#define GOLDEN 0x9E3779B97F4A7C15ULL
enum { STREAM_INIT = 0, STREAM_CHANNEL = 1, STREAM_NOISE = 2 };

static inline uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static inline uint64_t key_scalar(uint64_t s, uint64_t path, uint64_t stream) {
    uint64_t h = mix64(s + GOLDEN);
    h = mix64(h ^ path);
    return mix64(h ^ (stream + GOLDEN));
}

static inline double uniform_keyed(uint64_t k, uint64_t counter) {
    uint64_t z = mix64(k + (counter + 1) * GOLDEN);
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

/* ---- alpha-L model: eq:closed-loop, eq:pre_alpha ------------------------------------------------ */
static inline void rhs(double L, double a, double ah, double *dL, double *da, double *dah) {
    const double n1 = 0.0, n2 = 0.0; /* no disturbance (M = 0): the engines add w = 0 */
    double v1 = kv * L + n1;
#ifdef VNSIM_OWN_MATH
    double s_a, c_a, s_h, c_h; /* one range reduction per angle, as vnsim.dynamics.alpha_l.closed_loop */
    vn_sincos(a, &s_a, &c_a);
    vn_sincos(ah, &s_h, &c_h);
    *dL = K_L * (Ld - L) + v1 * (c_a - c_h);
    *da = v1 / L * (s_h - s_a) + K_alpha * (alphad - ah) + kw * a + n2 - kw * ah;
#else
    *dL = K_L * (Ld - L) + v1 * (cos(a) - cos(ah));
    *da = v1 / L * (sin(ah) - sin(a)) + K_alpha * (alphad - ah) + kw * a + n2 - kw * ah;
#endif
    *dah = K_alpha * (alphad - ah);
}

/* one classical RK4 step of length h of (L, alpha, alpha_hat), semantics.rk4_step */
static inline void rk4(double *x, double h) {
    double k1[3], k2[3], k3[3], k4[3], s[3];
    rhs(x[0], x[1], x[2], &k1[0], &k1[1], &k1[2]);
    for (int i = 0; i < 3; i++) s[i] = x[i] + 0.5 * h * k1[i];
    rhs(s[0], s[1], s[2], &k2[0], &k2[1], &k2[2]);
    for (int i = 0; i < 3; i++) s[i] = x[i] + 0.5 * h * k2[i];
    rhs(s[0], s[1], s[2], &k3[0], &k3[1], &k3[2]);
    for (int i = 0; i < 3; i++) s[i] = x[i] + h * k3[i];
    rhs(s[0], s[1], s[2], &k4[0], &k4[1], &k4[2]);
    double h6 = h / 6.0;
    for (int i = 0; i < 3; i++) x[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* ---- Gilbert-Elliott channel ------------------------------------------------------------------- */
static inline int in_range(double a) { return fabs(a) < HALF_PI; }

static inline double clip01(double v) { return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v); }

static void transition_probs(double L, double a, double *p12, double *p21) {
    int ok = in_range(a);
    double cs = ok ? COS(a) : 1.0;
    double r = ok ? L / (power * cs) : INFINITY;
    int finite = isfinite(r) && r > 0;
    double rs = finite ? r : 1.0;
    double q12 = 0.08 * sqrt(M_PI * rs / 2.0);
    double q21 = 0.08 * sqrt(M_PI / 2.0) * sqrt(rs) * EXP(-0.25 * rs) / -EXPM1(-0.25 * rs);
    *p12 = finite ? clip01(q12) : (r <= 0 ? 0.0 : 1.0);
    *p21 = finite ? clip01(q21) : (r <= 0 ? 1.0 : 0.0);
}

static inline double stationary_good(double p12, double p21) {
    double s = p12 + p21;
    return s > 0 ? p21 / s : 1.0;
}

static inline double n_step_good(int good, double p12, double p21, double n) {
    double pi = stationary_good(p12, p21);
    double lam_n = POW(1.0 - p12 - p21, n);
    return good ? pi + (1.0 - pi) * lam_n : pi * (1.0 - lam_n);
}

/* R_k of one transmission ("prefix"; directional antenna; no fades) and the chain state after it */
static int deliver(double L, double a, double L_prev, double a_prev, double gap, int *g, const double *u,
                   int P) {
    int n = 0;
    if (slot > 0.0 && in_range(a_prev)) n = (int)floor(gap / slot + 1e-9);
    if (n > 0) {
        double q12, q21;
        transition_probs(L_prev, a_prev, &q12, &q21);
        *g = u[0] < n_step_good(*g, q12, q21, (double)n);
    }
    int ok = in_range(a);
    double p12, p21;
    transition_probs(L, a, &p12, &p21);
    int R = 0, prefix = 1, blocked = !ok;
    for (int j = 0; j < P; j++) {
        double p_good = *g ? (1.0 - p12) : p21;
        if (ok) *g = u[j + 1] < p_good;
        prefix = prefix && (*g && !blocked);
        if (prefix) R += 1;
    }
    return R;
}

/* G(x) = E[2^-R] of the chain at stationarity, prefix law P(R >= j) = pi_G (1 - p12)^(j-1) */
static double G_markov(double L, double a, int P) {
    double law[PACKETS_MAX + 1];
    if (!in_range(a)) {
        for (int r = 0; r <= P; r++) law[r] = 0.0;
        law[0] = 1.0;
    } else {
        double p12, p21;
        transition_probs(L, a, &p12, &p21);
        double p_first = stationary_good(p12, p21), p_next = 1.0 - p12, prev = 1.0, pw = 1.0;
        for (int j = 1; j <= P; j++) {  /* p_next^(j-1) as a running product, as channel.base.prefix_law */
            double ge = p_first * pw;
            law[j - 1] = prev - ge;
            prev = ge;
            pw = pw * p_next;
        }
        law[P] = prev;
    }
    double total = law[0];
    for (int r = 1; r <= P; r++) total = total + law[r] * ldexp(1.0, -r);
    return total;
}

/* ---- (TI) ------------------------------------------------------------------------------------- */
static double schedule(double t, double L, double a, int P, int *outside) {
    if (scheme_et) { /* event_schedule: only the grid test transmits */
        *outside = 0;
        return INFINITY;
    }
    double G = G_markov(L, a, P);
    *outside = rho * G >= 1.0;
    double num = 1.0 - rho * G, den = rho * G + c;
    int unbounded = den <= num * 1e-300;
    double arg = num / (unbounded ? 1.0 : den);
    double T = num > 0 ? (unbounded ? INFINITY : LOG1P(arg) / L_e) : 0.0;
    if (*outside) T = T_floor;
    else if (T < T_floor) T = T_floor;
    return t + T;
}

/* ---- box quantizer (bound "none", on_saturation "count") ---------------------------------------- */
static inline double grow(double U_plus, double tau) {
    double g = EXP(L_e_box * tau);
    if (L_e_box == 0.0) return g * U_plus + tau * (L_w * M);
    return g * U_plus + (g - 1.0) * (L_w * M / L_e_box);
}

static double box_update(double y, double *xh, double U, int R, int P, int *saturated) {
    double s = (y - *xh + U) / (2.0 * U);
    *saturated = !(s >= 0.0 && s <= 1.0);
    if (R == 0) return U;
    double n_cells = (double)(1 << P);
    double width = 2.0 * U * ldexp(1.0, -R);
    double f = isfinite(s) ? floor(s * n_cells) : 0.0;
    double lo = f > 0.0 ? f : 0.0; /* Python max(f, 0.0), then min(., n_cells - 1) */
    int idx = (int)(n_cells - 1.0 < lo ? n_cells - 1.0 : lo);
    int coarse = idx >> (P - R);
    *xh = *xh - U + width * (coarse + 0.5);
    double Up = U * ldexp(1.0, -R);
    return U_min > Up ? U_min : Up;
}

/* ---- per path ----------------------------------------------------------------------------------- */
typedef struct {
    long n_tx, R_counts[PACKETS_MAX + 1], saturations, n_intervals, hist[11], *rate;
    double interval_sum, interval_min, outside_time, err[2], *stab_at, *stab_sup;
} Acc;

typedef struct { double U, t_last, t_next, k, L_prev, a_prev, lost; int g; } Link;

static FILE *logf_ = NULL;
static long cur_path = 0; /* the path being simulated (transmission logs) */

static void transmission(double t, double *x, Link *lk, uint64_t key_ch, Acc *acc, int P) {
    double L = x[0], a = x[1], u[PACKETS_MAX + 1];
    double gap = t - lk->t_last;
    double U_k = grow(lk->U, gap);
    uint64_t base = (uint64_t)lk->k * (uint64_t)(P + 1);
    for (int q = 0; q <= P; q++) u[q] = uniform_keyed(key_ch, base + q);
    int R = deliver(L, a, lk->L_prev, lk->a_prev, gap, &lk->g, u, P);
    int sat;
    double U_new = box_update(a, &x[2], U_k, R, P, &sat);
    int outside;
    double t_next = schedule(t, L, a, P, &outside);
    /* book_transmission (vnsim/metrics.py) */
    acc->n_tx += 1;
    acc->R_counts[R] += 1;
    if (sat) acc->saturations += 1;
    acc->outside_time += outside ? ((t_next < horizon ? t_next : horizon) - t) : 0.0;
    long rb = (long)(t / RATE_BIN + BOOK_EPS);
    if (rb > (long)n_rate - 1) rb = (long)n_rate - 1;
    acc->rate[rb] += 1;
    if (lk->k > 0.0) {
        acc->n_intervals += 1;
        acc->interval_sum += gap;
        if (gap < acc->interval_min) acc->interval_min = gap;
        long hb = (long)floor(gap / 0.01 + BOOK_EPS);
        acc->hist[hb < 10 ? hb : 10] += 1;
    }
    if (logf_) fprintf(logf_, "tx %ld %a %d %a %d\n", cur_path, t, R, U_k, sat);
    lk->U = U_new;
    lk->t_last = t;
    lk->t_next = t_next;
    lk->k += 1.0;
    lk->L_prev = L;
    lk->a_prev = a;
}

static inline double nan_max(double a, double b) { return (isnan(a) || isnan(b)) ? NAN : (a > b ? a : b); }

/* event_fires: |e|_inf > sigma |xbar|_inf, e = y - x_hat on the transmitted alpha, xbar = outputs - set-point
 * (inf_norm: |v[0]|, then np.maximum with each next |v[c]|, NaN propagating) */
static inline int et_fires(const double *x, const double *xb) {
    double e = x[1] - x[2];
    return fabs(e) > sigma * nan_max(fabs(xb[0]), fabs(xb[1]));
}

static void book_norm(Acc *acc, long i, double v, long m) {
    if (i % m == 0) acc->stab_at[i / m] = v;
    if (i > 0) {
        long b = (i - 1) / m;
        acc->stab_sup[b] = fmax(acc->stab_sup[b], v);
    }
}

/* returns the failure code (0 alive, 1 non-finite, 2 L <= 0, 3 lost link, 4 lost link at horizon) */
static int simulate_path(uint64_t path, Acc *acc, double *env_min, double *env_max, double *fail_time,
                         double *final) {
    const long N = (long)n_steps, m = (long)stab_m;
    const int P = (int)packets;
    const double sp[2] = {Ld, alphad};
    cur_path = (long)path;
    double x[3] = {L0, alpha0, 0.0}; /* L, alpha, alpha_hat (initial estimate 0) */
    uint64_t key_ch = key_scalar((uint64_t)seed, path, STREAM_CHANNEL);
    Link lk = {U0, 0.0, 0.0, 0.0, x[0], x[1], 0.0, 0};
    {
        double p12, p21;
        transition_probs(x[0], x[1], &p12, &p21);
        double u = uniform_keyed(key_scalar((uint64_t)seed, path, STREAM_INIT), 0);
        lk.g = (u < stationary_good(p12, p21)) && in_range(x[1]);
    }
    double xbar[2], xb[2];
    for (int k = 0; k < 2; k++) {
        xbar[k] = fabs(x[k] - sp[k]);
        xb[k] = x[k] - sp[k];
        if (x[k] < env_min[k]) env_min[k] = x[k];
        if (x[k] > env_max[k]) env_max[k] = x[k];
    }
    book_norm(acc, 0, nan_max(w_L * fabs(xb[0]), w_alpha * fabs(xb[1])), m);
    transmission(0.0, x, &lk, key_ch, acc, P);
    int code = 0;
    for (long i = 0; i < N; i++) {
        double t0 = i * dt, t1 = (i + 1) * dt, tau = t0;
        for (;;) { /* to the grid point, stopping exactly at scheduled transmissions */
            double t_next = lk.t_next;
            int due = (t_next < t1 + TIME_EPS) && (t_next < horizon - TIME_EPS);
            double target = due ? t_next : t1;
            if (target > tau) rk4(x, target - tau);
            tau = target;
            if (!due) break;
            transmission(t_next, x, &lk, key_ch, acc, P);
        }
        /* grid point i + 1: failure rules (semantics.grid_check) */
        int finite = isfinite(x[0]) && isfinite(x[1]) && isfinite(x[2]);
        double lost = !in_range(x[1]) ? lk.lost + dt : 0.0;
        lk.lost = lost;
        /* the model is undefined at L <= 0 and past the bearing bound |alpha| > pi (vnsim/dynamics/alpha_l.py) */
        code = !finite ? 1 : ((x[0] <= 0.0 || fabs(x[1]) > 3.141592653589793) ? 2
                              : (lost > lost_link_s + TIME_EPS ? 3 : 0));
        if (code) {
            *fail_time = t1;
            break;
        }
        for (int k = 0; k < 2; k++) {
            double xn = fabs(x[k] - sp[k]);
            acc->err[k] += 0.5 * (xbar[k] + xn) * dt; /* trapezoid */
            xbar[k] = xn;
            xb[k] = x[k] - sp[k];
        }
        book_norm(acc, i + 1, nan_max(w_L * fabs(xb[0]), w_alpha * fabs(xb[1])), m);
        double *mn = env_min + 2 * (i + 1), *mx = env_max + 2 * (i + 1);
        for (int k = 0; k < 2; k++) {
            if (x[k] < mn[k]) mn[k] = x[k];
            if (x[k] > mx[k]) mx[k] = x[k];
        }
        /* the grid test (checks_grid triggers), not at the last grid point */
        if (scheme_et && i + 1 < N && et_fires(x, xb)) transmission(t1, x, &lk, key_ch, acc, P);
    }
    for (int k = 0; k < 2; k++) {
        if (!isfinite(x[k])) x[k] = 0.0;
        final[k] = x[k];
    }
    if (!code && !in_range(isfinite(x[1]) ? x[1] : M_PI)) { /* reference.lost_at_horizon */
        code = 4;
        *fail_time = horizon;
    }
    return code;
}

static double now(clockid_t clock) {
    struct timespec ts;
    clock_gettime(clock, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
    long first = 0, n_paths = 100, repeat = 1, log_path = -1;
    int log_all = 0;
    for (int i = 1; i < argc; i++) {
        char *eq = strchr(argv[i], '=');
        if (!eq) { fprintf(stderr, "argument %s: expected key=value\n", argv[i]); return 2; }
        *eq = '\0';
        const char *k = argv[i], *v = eq + 1;
        if (!strcmp(k, "first")) { first = atol(v); continue; }
        if (!strcmp(k, "paths")) { n_paths = atol(v); continue; }
        if (!strcmp(k, "repeat")) { repeat = atol(v); continue; }
        if (!strcmp(k, "log")) {
            if (!strcmp(v, "all")) log_all = 1;
            else log_path = atol(v);
            continue;
        }
        if (!strcmp(k, "scheme")) {
            if (strcmp(v, "ST-markov") && strcmp(v, "ET")) {
                fprintf(stderr, "scheme: ST-markov or ET, not %s\n", v);
                return 2;
            }
            scheme_et = !strcmp(v, "ET");
            continue;
        }
        size_t j = 0;
        for (; j < sizeof KEYS / sizeof KEYS[0]; j++)
            if (!strcmp(k, KEYS[j].name)) { *KEYS[j].v = strtod(v, NULL); break; }
        if (j == sizeof KEYS / sizeof KEYS[0]) { fprintf(stderr, "unknown key %s\n", k); return 2; }
    }
    if ((int)packets > PACKETS_MAX || packets < 1) { fprintf(stderr, "packets: 1..%d\n", PACKETS_MAX); return 2; }
    const long N = (long)n_steps, n_stab = N / (long)stab_m + 1;
    /* per path, as the fast engine keeps them; the envelopes are over all paths of the run */
    Acc *acc = calloc(n_paths, sizeof(Acc));
    int *code = calloc(n_paths, sizeof(int));
    double *fail_time = malloc(n_paths * sizeof(double)), *final = malloc(2 * n_paths * sizeof(double));
    double *env_min = malloc(2 * (N + 1) * sizeof(double)), *env_max = malloc(2 * (N + 1) * sizeof(double));
    for (long p = 0; p < n_paths; p++) {
        acc[p].rate = calloc((size_t)n_rate, sizeof(long));
        acc[p].stab_at = malloc(n_stab * sizeof(double));
        acc[p].stab_sup = malloc(n_stab * sizeof(double));
    }
    double best = INFINITY, best_cpu = INFINITY;
    for (long r = 0; r < repeat; r++) {
        for (long i = 0; i < 2 * (N + 1); i++) { env_min[i] = INFINITY; env_max[i] = -INFINITY; }
        logf_ = (log_all && r == 0) ? stdout : NULL;
        double t0 = now(CLOCK_MONOTONIC), c0 = now(CLOCK_PROCESS_CPUTIME_ID);
        for (long p = 0; p < n_paths; p++) {
            Acc *a = &acc[p];
            long *rate = a->rate;
            double *sa = a->stab_at, *ss = a->stab_sup;
            memset(a, 0, sizeof(Acc));
            memset(rate, 0, (size_t)n_rate * sizeof(long));
            for (long b = 0; b < n_stab; b++) sa[b] = ss[b] = NAN;
            a->rate = rate; a->stab_at = sa; a->stab_sup = ss;
            a->interval_min = INFINITY;
            fail_time[p] = NAN;
            code[p] = simulate_path((uint64_t)(first + p), a, env_min, env_max, &fail_time[p], &final[2 * p]);
        }
        double wall = now(CLOCK_MONOTONIC) - t0, cpu = now(CLOCK_PROCESS_CPUTIME_ID) - c0;
        logf_ = NULL;
        if (wall < best) best = wall;
        if (cpu < best_cpu) best_cpu = cpu;
    }
    for (long p = 0; p < n_paths; p++) {
        Acc *a = &acc[p];
        printf("%ld %ld %d %d %.17g %.17g %.17g %.17g %.17g", first + p, a->n_tx, code[p] != 0, code[p],
               fail_time[p], a->err[0], a->err[1], final[2 * p], final[2 * p + 1]);
        for (int r = 0; r <= (int)packets; r++) printf(" %ld", a->R_counts[r]);
        printf(" %ld\n", a->saturations);
    }
    double chk = 0.0;
    for (long i = 0; i < 2 * (N + 1); i++)
        if (isfinite(env_min[i]) && isfinite(env_max[i])) chk += env_max[i] - env_min[i];
    printf("wall_s %.9g\ncpu_s %.9g\nenvelope_checksum %.17g\n", best, best_cpu, chk);
    if (log_path >= 0) { /* rerun one path with its transmission log */
        Acc a;
        memset(&a, 0, sizeof a);
        a.rate = calloc((size_t)n_rate, sizeof(long));
        a.stab_at = malloc(n_stab * sizeof(double));
        a.stab_sup = malloc(n_stab * sizeof(double));
        for (long b = 0; b < n_stab; b++) a.stab_at[b] = a.stab_sup[b] = NAN;
        a.interval_min = INFINITY;
        double ft = NAN, fin[2];
        logf_ = stdout;
        simulate_path((uint64_t)log_path, &a, env_min, env_max, &ft, fin);
    }
    return 0;
}
