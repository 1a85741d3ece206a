/* The simulator's per-window kernels in C: the kernel's columns on the pattern, one window
 * of every DVS pixel with the shot noise in it, and the plant over one window.
 *
 * Compiled and loaded by ebvs_cert/sim/kernels.py (ctypes), with -ffp-contract=off so that
 * every product and sum is rounded as written (no fused multiply-add): the results are the
 * ones of the same arithmetic in Python or numpy, bit for bit, which the tests check.
 * Arrays are C-contiguous; the Python side checks their types and lengths before any call.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

/* u[k, c] = u_cols[c] - g x[k]; lohi = (min, max) of g x, both NaN if any g x is NaN. */
void ebvs_column_grid(const double *x, long n, double g, const double *u_cols, long nu, double *u,
                      double *lohi)
{
    double lo = INFINITY, hi = -INFINITY;
    int bad = 0;
    for (long k = 0; k < n; ++k) {
        double s = g * x[k];
        bad |= s != s;
        if (s < lo) lo = s;
        if (s > hi) hi = s;
        double *row = u + k * nu;
        for (long c = 0; c < nu; ++c) row[c] = u_cols[c] - s;
    }
    lohi[0] = bad ? NAN : lo;
    lohi[1] = bad ? NAN : hi;
}

/* Eight doubles in one vector (GCC and Clang): the compiler lowers it to the machine's widest
 * registers; the pass over the pixels takes eight at a time whatever the row's length. */
#if (defined(__GNUC__) && __GNUC__ >= 9) || defined(__clang__)
#define EBVS_VECTOR 1
typedef double v8d __attribute__((vector_size(64)));
typedef long long v8l __attribute__((vector_size(64)));
typedef uint8_t v8b __attribute__((vector_size(8)));
static inline v8d load8(const double *p)
{
    v8d v;
    memcpy(&v, p, sizeof v);
    return v;
}
static inline void store8(double *p, v8d v) { memcpy(p, &v, sizeof v); }
#endif

/* Index of the lowest set bit of a non-zero word. */
static inline int lowest_bit(uint64_t m)
{
#if defined(__GNUC__) || defined(__clang__)
    return __builtin_ctzll(m);
#else
    int i = 0;
    while (!(m & 1u)) { m >>= 1; ++i; }
    return i;
#endif
}

/* The pixels' state and buffers of ebvs_window_events, set once by the caller (kernels.py
 * mirrors this layout with ctypes); out receives
 * (pixel events, noise events, net count ON - OFF). */
typedef struct {
    long nu, npix;
    double *ref;
    const double *c_on, *c_off;
    double *t_last;
    double refr, leak;
    double *ev_t;
    int64_t *ev_pix;
    int8_t *ev_p;
    long cap, store;
    uint8_t *flags;
    long nwords;
    const double *noise_t;
    const int64_t *noise_pix;
    const int8_t *noise_p;
    long n_noise;
    int64_t *noise_pos;
    int64_t out[3];
} ebvs_window_state;

/* One window of every pixel (pixel p in row p / nu, column p % nu), then the shot noise.
 *
 * Per sub-interval [times[k], times[k + 1]]: every reference falls by the leak and both
 * thresholds are tested in one pass (byte flags); the flagged pixels, found eight at a time,
 * fire one by one at the interpolated crossing times, delayed to the end of the refractory
 * period or, past the sub-interval's end, left to the next one. */
void ebvs_window_events(const double *restrict L, const double *restrict times, long K,
                        ebvs_window_state *st)
{
    const long nu = st->nu, npix = st->npix, cap = st->cap, n_noise = st->n_noise;
    const long nwords = st->nwords < (npix + 7) / 8 ? st->nwords : (npix + 7) / 8;
    const int store = st->store != 0;
    const double refr = st->refr, leak = st->leak;
    double *restrict ref = st->ref, *restrict t_last = st->t_last;
    const double *restrict c_on = st->c_on, *restrict c_off = st->c_off;
    double *restrict ev_t = st->ev_t;
    int64_t *restrict ev_pix = st->ev_pix;
    int8_t *restrict ev_p = st->ev_p;
    uint8_t *restrict flags = st->flags;
    const double *restrict noise_t = st->noise_t;
    const int64_t *restrict noise_pix = st->noise_pix;
    const int8_t *restrict noise_p = st->noise_p;
    int64_t *restrict noise_pos = st->noise_pos;
    int64_t n_ev = 0, net = 0;
    for (long k = 0; k < K; ++k) {
        double t0 = times[k], t1 = times[k + 1];
        double d = leak * (t1 - t0);
        const double *row0 = L + k * nu, *row = L + (k + 1) * nu;
        for (long p0 = 0; p0 < npix; p0 += nu) { /* a row of pixels sees the columns in order */
            long c = 0;
#ifdef EBVS_VECTOR
            const v8d dv = {d, d, d, d, d, d, d, d};
            for (; c + 8 <= nu; c += 8) { /* eight pixels at a time, each rounded as alone */
                long p = p0 + c;
                v8d r = load8(ref + p) - dv;
                store8(ref + p, r);
                v8d l1 = load8(row + c);
                v8l f = ((l1 - r) >= load8(c_on + p)) | ((r - l1) >= load8(c_off + p));
                v8b fb = __builtin_convertvector(f & 1, v8b);
                memcpy(flags + p, &fb, sizeof fb);
            }
#endif
            for (; c < nu; ++c) {
                long p = p0 + c;
                double r = ref[p] - d;
                ref[p] = r;
                double l1 = row[c];
                flags[p] = (uint8_t)((l1 - r >= c_on[p]) | (r - l1 >= c_off[p]));
            }
        }
        for (long w = 0; w < nwords; ++w) {
            uint64_t m;
            memcpy(&m, flags + 8 * w, 8);
            while (m != 0) { /* each set byte's pixel, in order */
                long p = 8 * w + (lowest_bit(m) >> 3);
                m &= m - 1;
                if (p >= npix) break; /* bytes past the last pixel are not pixels */
                double r = ref[p], con = c_on[p], coff = c_off[p];
                long c = p % nu;
                double l1 = row[c], l0 = row0[c];
                double span = t1 - t0, dl = l1 - l0, tl = t_last[p];
                for (;;) {
                    double level;
                    int pol;
                    if (l1 - r >= con) {
                        level = r + con;
                        pol = 1;
                    } else if (r - l1 >= coff) {
                        level = r - coff;
                        pol = -1;
                    } else {
                        break;
                    }
                    double tc;
                    if (dl != 0.0) {
                        tc = t0 + (level - l0) / dl * span;
                        if (tc < t0) tc = t0;
                        else if (tc > t1) tc = t1;
                    } else {
                        tc = t0;
                    }
                    double ready = tl + refr;
                    double te = ready > tc ? ready : tc;
                    if (te > t1) break; /* refractory: the crossing waits for the next interval */
                    r = level;
                    tl = te;
                    net += pol;
                    if (store && n_ev < cap) {
                        ev_t[n_ev] = te;
                        ev_pix[n_ev] = p;
                        ev_p[n_ev] = (int8_t)pol;
                    }
                    ++n_ev;
                }
                ref[p] = r;
                t_last[p] = tl;
            }
        }
    }
    int64_t n_nz = 0;
    long j = noise_pos[0] > 0 ? (long)noise_pos[0] : 0;
    double t_start = times[0], t_end = times[K];
    while (j < n_noise && noise_t[j] < t_end) {
        if (noise_t[j] >= t_start) {
            net += noise_p[j];
            int64_t m = n_ev + n_nz;
            if (store && m < cap) {
                ev_t[m] = noise_t[j];
                ev_pix[m] = noise_pix[j];
                ev_p[m] = noise_p[j];
            }
            ++n_nz;
        }
        ++j;
    }
    noise_pos[0] = j;
    st->out[0] = n_ev;
    st->out[1] = n_nz;
    st->out[2] = net;
}

/* The plant's xddot at velocity vs and command u, the coefficients blended by the switch. */
static inline double accel(double vs, double u, const double *pf, const double *pb, double beta)
{
    double sw = 0.5 * (1.0 + tanh(beta * vs));
    double p1 = sw * pf[0] + (1 - sw) * pb[0];
    double p2 = sw * pf[1] + (1 - sw) * pb[1];
    double p3 = sw * pf[2] + (1 - sw) * pb[2];
    return -p1 * vs + p2 * u - p3;
}

/* nsub RK4 steps of x' = v, v' = accel(v, u) over one window, the command held; the samples
 * (start included) go to out_t, out_x, out_v and the end state to xv_end. */
void ebvs_rk4_window(double x, double v, double u, double t0, double dt, long nsub, const double *pf,
                     const double *pb, double beta, double *out_t, double *out_x, double *out_v,
                     double *xv_end)
{
    double h = dt / nsub;
    out_t[0] = t0;
    out_x[0] = x;
    out_v[0] = v;
    for (long k = 0; k < nsub; ++k) {
        double v1 = v;
        double a1 = accel(v1, u, pf, pb, beta);
        double v2 = v + 0.5 * h * a1;
        double a2 = accel(v2, u, pf, pb, beta);
        double v3 = v + 0.5 * h * a2;
        double a3 = accel(v3, u, pf, pb, beta);
        double v4 = v + h * a3;
        double a4 = accel(v4, u, pf, pb, beta);
        x += h / 6 * (v1 + 2 * v2 + 2 * v3 + v4);
        v += h / 6 * (a1 + 2 * a2 + 2 * a3 + a4);
        out_t[k + 1] = t0 + (k + 1) * h;
        out_x[k + 1] = x;
        out_v[k + 1] = v;
    }
    xv_end[0] = x;
    xv_end[1] = v;
}
