/* Evaluate one of vnsim's elementary functions in C (vnsim_elementary.h) on arguments from a file.
 *
 * Build: cc -O2 -ffp-contract=off -o elementary_driver elementary_driver.c -lm (floor only: exact)
 * Usage: elementary_driver FUNC IN OUT
 *   IN  raw little-endian float64: n arguments (sin, cos, sincos, exp, expm1, log, log1p) or
 *       2n (arctan2: n values of y, then n of x; power: n of x, then n of y)
 *   OUT raw float64: n results (sincos: n sines, then n cosines)
 * tests/test_c_elementary.py writes IN with NumPy and compares OUT with the Python functions bit by bit.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vnsim_elementary.h"

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s FUNC IN OUT\n", argv[0]);
        return 2;
    }
    const char *fn = argv[1];
    int two = !strcmp(fn, "arctan2") || !strcmp(fn, "power");
    FILE *f = fopen(argv[2], "rb");
    if (!f) { perror(argv[2]); return 1; }
    fseek(f, 0, SEEK_END);
    long bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    size_t m = (size_t)bytes / sizeof(double), n = two ? m / 2 : m;
    double *in = malloc(m * sizeof(double) + 1), *out = malloc(2 * n * sizeof(double) + 1);
    if (fread(in, sizeof(double), m, f) != m) { fprintf(stderr, "short read\n"); return 1; }
    fclose(f);
    if (!strcmp(fn, "sin")) for (size_t i = 0; i < n; i++) out[i] = vn_sin(in[i]);
    else if (!strcmp(fn, "cos")) for (size_t i = 0; i < n; i++) out[i] = vn_cos(in[i]);
    else if (!strcmp(fn, "sincos")) for (size_t i = 0; i < n; i++) vn_sincos(in[i], &out[i], &out[n + i]);
    else if (!strcmp(fn, "arctan2")) for (size_t i = 0; i < n; i++) out[i] = vn_arctan2(in[i], in[n + i]);
    else if (!strcmp(fn, "exp")) for (size_t i = 0; i < n; i++) out[i] = vn_exp(in[i]);
    else if (!strcmp(fn, "expm1")) for (size_t i = 0; i < n; i++) out[i] = vn_expm1(in[i]);
    else if (!strcmp(fn, "log")) for (size_t i = 0; i < n; i++) out[i] = vn_log(in[i]);
    else if (!strcmp(fn, "log1p")) for (size_t i = 0; i < n; i++) out[i] = vn_log1p(in[i]);
    else if (!strcmp(fn, "power")) for (size_t i = 0; i < n; i++) out[i] = vn_power(in[i], in[n + i]);
    else { fprintf(stderr, "unknown function %s\n", fn); return 2; }
    size_t n_out = !strcmp(fn, "sincos") ? 2 * n : n;
    f = fopen(argv[3], "wb");
    if (!f || fwrite(out, sizeof(double), n_out, f) != n_out) { perror(argv[3]); return 1; }
    fclose(f);
    return 0;
}
