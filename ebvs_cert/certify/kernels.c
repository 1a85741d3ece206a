/* The sampled loop's compiled kernels: the period map (windows, median, law (8), held
 * command, switched plant in closed form, with each window's Jacobians) and the worst-case
 * sums of the loop under bounded inputs.
 *
 * Built and loaded by ebvs_cert/certify/kernels.py (ctypes) with -ffp-contract=off: every
 * operation is rounded as written. The period map is the Python step of
 * ebvs_cert/certify/sampled.py (SampledLoop.step), operation for operation; the tests check
 * the two agree on every window and the map bit for bit against the numba kernel it replaced.
 * Arrays are C-contiguous and of the sizes the Python side checks before any call.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

/* Flags per window (the same bits as kernels.py). */
#define TIE_Q 1
#define TIE_L 2
#define HIGH_GAIN_ZONE 4
#define SATURATED 8
#define STUCK 16
#define ZERO_VELOCITY 32

/* Law (8): u and its partial derivatives in (xv_hat, v_hat, p1, p2, p3). */
static void law_and_gradient(double t, double xv, double vh, double p1, double p2, double p3, double a,
                             double w, double K, double g[6])
{
    double s = sin(w * t), c = cos(w * t);
    double a3 = a * (a * a);
    double num = p3 + a * w * p1 * c - a * w * w * s - K * (xv * vh - a3 * w * w * s * c * c);
    double u = num / p2;
    g[0] = u;
    g[1] = -K * vh / p2;
    g[2] = -K * xv / p2;
    g[3] = a * w * c / p2;
    g[4] = -u / p2;
    g[5] = 1.0 / p2;
}

/* a before b in numpy's sort order (NaN last). */
static inline int sort_before(double a, double b) { return a < b || (b != b && a == a); }

/* Index of the median of w[:m] in a stable sort, and whether two sorted values tie. */
static long median_index(const double *w, long m, double tie_tol, int *tie)
{
    long order[64];
    for (long j = 0; j < m; ++j) { /* stable insertion sort */
        long i = j;
        while (i > 0 && sort_before(w[j], w[order[i - 1]])) {
            order[i] = order[i - 1];
            --i;
        }
        order[i] = j;
    }
    double scale = 1e-12;
    for (long j = 0; j < m; ++j) {
        double v = fabs(w[j]);
        if (v > scale) scale = v;
    }
    *tie = 0;
    for (long j = 0; j < m - 1; ++j)
        if (w[order[j + 1]] - w[order[j]] <= tie_tol * scale) *tie = 1;
    return order[m / 2];
}

/* One mode of the plant over h: end state and J (2, 3) in (x0, v0, u). */
static void mode_flow(double x0, double v0, double u, double h, double p1, double p2, double p3, double J[2][3],
                      double *x1, double *v1)
{
    double c = (p2 * u - p3) / p1;
    double e = exp(-p1 * h);
    *x1 = x0 + c * h + (v0 - c) * (1.0 - e) / p1;
    *v1 = c + (v0 - c) * e;
    double dc_du = p2 / p1;
    J[0][0] = 1.0;
    J[0][1] = (1.0 - e) / p1;
    J[0][2] = dc_du * (h - (1.0 - e) / p1);
    J[1][0] = 0.0;
    J[1][1] = e;
    J[1][2] = dc_du * (1.0 - e);
}

/* The plant over one window (a reversal inside it switches the constants): end state, J, stuck. */
static int window_flow(double x0, double v0, double u, double h, const double *pf, const double *pb, double J[2][3],
                       double *x1, double *v1)
{
    int fwd = v0 > 0;
    const double *p = fwd ? pf : pb, *q = fwd ? pb : pf;
    double c = (p[1] * u - p[2]) / p[0];
    if ((c > 0) == fwd || c == 0.0) {
        mode_flow(x0, v0, u, h, p[0], p[1], p[2], J, x1, v1);
        return 0;
    }
    double ratio = -c / (v0 - c);
    double tau = -log(ratio) / p[0];
    if (tau >= h) {
        mode_flow(x0, v0, u, h, p[0], p[1], p[2], J, x1, v1);
        return 0;
    }
    double p1 = p[0];
    double dc_du = p[1] / p1;
    double dtau[3] = {0.0, 1.0 / (p1 * (v0 - c)), -dc_du * v0 / (p1 * c * (v0 - c))};
    double xc = x0 + c * tau + v0 / p1;
    double dxc[3] = {1.0 + c * dtau[0], 1.0 / p1 + c * dtau[1], dc_du * tau + c * dtau[2]};
    double cq = (q[1] * u - q[2]) / q[0];
    if ((cq > 0) == fwd || cq == 0.0) {
        for (int i = 0; i < 3; ++i) {
            J[0][i] = dxc[i];
            J[1][i] = 0.0;
        }
        *x1 = xc;
        *v1 = 0.0;
        return 1;
    }
    double r = h - tau;
    double J2[2][3];
    mode_flow(xc, 0.0, u, r, q[0], q[1], q[2], J2, x1, v1);
    double acc2 = q[1] * u - q[2];
    double f0 = *v1, f1 = -q[0] * *v1 + acc2;
    for (int i = 0; i < 3; ++i) {
        J[0][i] = J2[0][0] * dxc[i] - f0 * dtau[i];
        J[1][i] = J2[1][0] * dxc[i] - f1 * dtau[i];
    }
    J[0][2] += J2[0][2];
    J[1][2] += J2[1][2];
    return 0;
}

/* `steps` windows from z0 at t_k = phase + k dt; the state is (x, v, x_{k-1}, ..., x_{k-m}).
 * Fills zs (steps, n), As (steps, n, n), Bs (steps, n, 2), us, flags, sel (steps, 2), dus
 * (steps, n), duds (steps, 2) (As, Bs, dus, duds, sel, flags zeroed by the caller) and z_end;
 * returns the windows run (fewer than steps where a window starts at zero velocity, its flag
 * ZERO_VELOCITY). u_max <= 0: no limit. */
long ebvs_period_map(double phase, const double *z0, long steps, double dt, long m, const double *pf,
                     const double *pb, double a, double w, double K, double beta, int on_reference, int sharp,
                     double u_max, double tie_tol, double high_gain, const double *lf, const double *lb,
                     double *z_end, double *zs, double *As, double *Bs, double *us, int64_t *flags,
                     int64_t *sel, double *dus, double *duds)
{
    const long n = m + 2;
    double z[66], znew[66], xs[65], q[64], ell[64], du[66], J[2][3], g[6];
    memcpy(z, z0, (size_t)n * sizeof(double));
    for (long k = 0; k < steps; ++k) {
        double t = phase + k * dt;
        memcpy(zs + k * n, z, (size_t)n * sizeof(double));
        xs[0] = z[0];
        for (long j = 1; j < m + 1; ++j) xs[j] = z[1 + j];
        for (long j = 0; j < m; ++j) {
            q[j] = (xs[j] * xs[j] - xs[j + 1] * xs[j + 1]) / (2 * dt);
            ell[j] = (xs[j] - xs[j + 1]) / dt;
        }
        int tq, tl;
        long iq = median_index(q, m, tie_tol, &tq);
        long il = median_index(ell, m, tie_tol, &tl);
        sel[2 * k] = iq;
        sel[2 * k + 1] = il;
        int64_t fl = (tq ? TIE_Q : 0) | (tl ? TIE_L : 0);
        double vh = ell[il];
        double sw = on_reference ? cos(w * t) : vh;
        double s, ds;
        if (sharp) {
            s = sw > 0 ? 1.0 : 0.0;
            ds = 0.0;
        } else {
            double th = tanh(beta * sw);
            s = 0.5 * (1.0 + th);
            ds = 0.5 * beta * (1.0 - th * th);
        }
        double p1 = s * lf[0] + (1 - s) * lb[0];
        double p2 = s * lf[1] + (1 - s) * lb[1];
        double p3 = s * lf[2] + (1 - s) * lb[2];
        law_and_gradient(t, q[iq], vh, p1, p2, p3, a, w, K, g);
        double u = g[0], g0 = g[1], g1 = g[2];
        if (ds != 0.0 && !on_reference) g1 += ds * (g[3] * (lf[0] - lb[0]) + g[4] * (lf[1] - lb[1]) + g[5] * (lf[2] - lb[2]));
        if (!sharp && !on_reference && fabs(beta * vh) < high_gain) fl |= HIGH_GAIN_ZONE;
        for (long j = 0; j < n; ++j) du[j] = 0.0;
        long pos_q0 = iq == 0 ? 0 : 1 + iq, pos_l0 = il == 0 ? 0 : 1 + il;
        du[pos_q0] += g0 * xs[iq] / dt;
        du[1 + iq + 1] -= g0 * xs[iq + 1] / dt;
        du[pos_l0] += g1 / dt;
        du[1 + il + 1] -= g1 / dt;
        double d0 = g0, d1 = g1;
        if (u_max > 0 && fabs(u) > u_max) {
            u = copysign(u_max, u);
            for (long j = 0; j < n; ++j) du[j] = 0.0;
            d0 = d1 = 0.0;
            fl |= SATURATED;
        }
        memcpy(dus + k * n, du, (size_t)n * sizeof(double));
        duds[2 * k] = d0;
        duds[2 * k + 1] = d1;
        if (z[1] == 0.0) {
            flags[k] = fl | ZERO_VELOCITY;
            memcpy(z_end, z, (size_t)n * sizeof(double));
            return k;
        }
        double x1, v1;
        if (window_flow(z[0], z[1], u, dt, pf, pb, J, &x1, &v1)) fl |= STUCK;
        double *A = As + k * n * n, *B = Bs + k * n * 2;
        for (int i = 0; i < 2; ++i) {
            A[i * n + 0] += J[i][0];
            A[i * n + 1] += J[i][1];
            for (long j = 0; j < n; ++j) A[i * n + j] += J[i][2] * du[j];
            B[i * 2 + 0] = J[i][2] * d0;
            B[i * 2 + 1] = J[i][2] * d1;
        }
        A[2 * n + 0] = 1.0;
        for (long j = 3; j < n; ++j) A[j * n + j - 1] = 1.0;
        znew[0] = x1;
        znew[1] = v1;
        znew[2] = z[0];
        for (long j = 3; j < n; ++j) znew[j] = z[j - 1];
        memcpy(z, znew, (size_t)n * sizeof(double));
        us[k] = u;
        flags[k] = fl;
    }
    memcpy(z_end, z, (size_t)n * sizeof(double));
    return steps;
}

/* out (r, c) = X (r, k) Y (k, c), row-major. */
static void matmul(const double *X, const double *Y, double *out, long r, long k, long c)
{
    for (long i = 0; i < r; ++i)
        for (long j = 0; j < c; ++j) {
            double acc = 0.0;
            for (long l = 0; l < k; ++l) acc += X[i * k + l] * Y[l * c + j];
            out[i * c + j] = acc;
        }
}

/* G[k, j] (N, N, n, p): the response at step k to the input of step k - N + j. work: 3 n^2 doubles. */
void ebvs_responses(const double *A, const double *B, long N, long n, long p, double *G, double *work)
{
    double *Phi = work, *tmp = work + n * n;
    const long blk = n * p;
    for (long i = 0; i < n * n; ++i) Phi[i] = 0.0;
    for (long i = 0; i < n; ++i) Phi[i * n + i] = 1.0;
    for (long s = 0; s < N; ++s) {
        long j = (N - 1 - s) % N;
        matmul(Phi, B + j * blk, G + (N - 1 - s) * blk, n, n, p);
        matmul(Phi, A + j * n * n, tmp, n, n, n);
        memcpy(Phi, tmp, (size_t)(n * n) * sizeof(double));
    }
    for (long k = 1; k < N; ++k) {
        for (long j = 0; j < N - 1; ++j)
            matmul(A + (k - 1) * n * n, G + ((k - 1) * N + j + 1) * blk, G + (k * N + j) * blk, n, n, p);
        memcpy(G + (k * N + N - 1) * blk, B + (k - 1) * blk, (size_t)blk * sizeof(double));
    }
}

/* The worst-case sums, rest bounds and fewest periods of the steps k0 <= k < k1 (see
 * certify/peak_sums.py). total, tail: (k1 - k0, D), zeroed by the caller. work: 3 n^2 + (n + 1) N p
 * + 2 D (n + 1) doubles. Returns the fewest periods summed. */
long ebvs_peak_rows(const double *A, const double *G, const double *d, const double *C, long N, long n, long p,
                    long D, double tail_tol, long max_periods, long k0, long k1, double *total, double *tail,
                    double *work)
{
    const long np_ = N * p;
    double *M = work, *tmp = M + n * n, *Mq = tmp + n * n, *Gk = Mq + n * n, *dw = Gk + n * np_;
    double *W = dw + np_, *Wn = W + D * n, *R = Wn + D * n, *done = R + D;
    long periods = max_periods;
    for (long j = 0; j < N; ++j)
        for (long qq = 0; qq < p; ++qq) dw[j * p + qq] = d[qq];
    for (long k = k0; k < k1; ++k) {
        long i = k - k0;
        for (long a = 0; a < n * n; ++a) M[a] = 0.0;
        for (long a = 0; a < n; ++a) M[a * n + a] = 1.0;
        for (long s = 0; s < N; ++s) { /* Phi(k, k - N) = A_{k-1} ... A_{k-N} */
            matmul(A + ((k + s) % N) * n * n, M, tmp, n, n, n);
            memcpy(M, tmp, (size_t)(n * n) * sizeof(double));
        }
        for (long j = 0; j < N; ++j) /* columns: the responses of one period's inputs */
            for (long qq = 0; qq < p; ++qq)
                for (long r = 0; r < n; ++r) Gk[r * np_ + j * p + qq] = G[((k * N + j) * n + r) * p + qq];
        double F = 0.0;
        for (long col = 0; col < np_; ++col) {
            double ss = 0.0;
            for (long r = 0; r < n; ++r) ss += Gk[r * np_ + col] * Gk[r * np_ + col];
            F += sqrt(ss) * dw[col];
        }
        double S = 0.0;
        long Q = 0;
        for (long a = 0; a < n * n; ++a) Mq[a] = 0.0;
        for (long a = 0; a < n; ++a) Mq[a * n + a] = 1.0;
        int reached = 0;
        while (Q < 100 * max_periods) {
            double ss = 0.0;
            for (long a = 0; a < n * n; ++a) ss += Mq[a] * Mq[a];
            double nq = sqrt(ss);
            if (nq <= 0.5 && Q > 0) {
                S = S / (1.0 - nq);
                reached = 1;
                break;
            }
            S += nq;
            matmul(Mq, M, tmp, n, n, n);
            memcpy(Mq, tmp, (size_t)(n * n) * sizeof(double));
            ++Q;
        }
        if (!reached) S = INFINITY;
        memcpy(W, C, (size_t)(D * n) * sizeof(double));
        for (long c = 0; c < D; ++c) done[c] = 0.0;
        long it = 0;
        for (;;) {
            /* R = |W Gk| dw */
            for (long c = 0; c < D; ++c) {
                double acc = 0.0;
                for (long col = 0; col < np_; ++col) {
                    double v = 0.0;
                    for (long r = 0; r < n; ++r) v += W[c * n + r] * Gk[r * np_ + col];
                    acc += fabs(v) * dw[col];
                }
                R[c] = acc;
            }
            ++it;
            matmul(W, M, Wn, D, n, n);
            memcpy(W, Wn, (size_t)(D * n) * sizeof(double));
            int all_done = 1;
            for (long c = 0; c < D; ++c) {
                if (done[c] != 0.0) continue;
                total[i * D + c] += R[c];
                double ss = 0.0;
                for (long r = 0; r < n; ++r) ss += W[c * n + r] * W[c * n + r];
                tail[i * D + c] = F * sqrt(ss) * S;
                if (tail[i * D + c] <= tail_tol * total[i * D + c] || it >= max_periods) {
                    done[c] = 1.0;
                    if (it < periods) periods = it;
                } else {
                    all_done = 0;
                }
            }
            if (all_done) break;
        }
    }
    return periods;
}

/* Law (8) and its gradient (as in the period map), for the tests against the symbolic law. */
void ebvs_law_and_gradient(double t, double xv, double vh, double p1, double p2, double p3, double a, double w,
                           double K, double *g)
{
    law_and_gradient(t, xv, vh, p1, p2, p3, a, w, K, g);
}

/* The median's selection (as in the period map), for the tests against numpy's stable sort. */
long ebvs_median_index(const double *w, long m, double tie_tol, int64_t *tie)
{
    int t;
    long i = median_index(w, m, tie_tol, &t);
    *tie = t;
    return i;
}

/* The product A_{N-1} ... A_0 / r^N (r = 1: the monodromy) into M (n, n). work: n^2 doubles. */
void ebvs_monodromy(const double *A, long N, long n, double r, double *M, double *work)
{
    for (long a = 0; a < n * n; ++a) M[a] = 0.0;
    for (long a = 0; a < n; ++a) M[a * n + a] = 1.0;
    for (long k = 0; k < N; ++k) {
        matmul(A + k * n * n, M, work, n, n, n);
        for (long a = 0; a < n * n; ++a) M[a] = work[a] / r;
    }
}

/* The construction of the discrete certificate's tight sequence (its proof is the independent
 * re-check in Python): with A~_k = A_k / r, W = sum_k Phi_k^T Q Phi_k (Phi_0 = I,
 * Phi_{k+1} = A~_k Phi_k). work: 4 n^2 doubles. */
void ebvs_gramian(const double *A, long N, long n, double r, const double *Q, double *W, double *work)
{
    double *Phi = work, *T = work + n * n, *S = work + 2 * n * n, *At = work + 3 * n * n;
    for (long a = 0; a < n * n; ++a) {
        W[a] = 0.0;
        Phi[a] = 0.0;
    }
    for (long a = 0; a < n; ++a) Phi[a * n + a] = 1.0;
    for (long k = 0; k < N; ++k) {
        matmul(Q, Phi, T, n, n, n); /* W += Phi^T Q Phi */
        for (long i = 0; i < n; ++i)
            for (long j = 0; j < n; ++j) {
                double acc = 0.0;
                for (long l = 0; l < n; ++l) acc += Phi[l * n + i] * T[l * n + j];
                W[i * n + j] += acc;
            }
        for (long a = 0; a < n * n; ++a) At[a] = A[k * n * n + a] / r;
        matmul(At, Phi, S, n, n, n);
        memcpy(Phi, S, (size_t)(n * n) * sizeof(double));
    }
}

/* The backward recursion P_k = A~_k^T P_{k+1} A~_k + Q from P_N = P0, each P_k stored
 * symmetrised into P (N, n, n). work: 3 n^2 doubles. */
void ebvs_backward_sequence(const double *A, long N, long n, double r, const double *Q, const double *P0,
                            double *P, double *work)
{
    double *nxt = work, *T = work + n * n, *At = work + 2 * n * n;
    for (long i = 0; i < n; ++i)
        for (long j = 0; j < n; ++j) nxt[i * n + j] = 0.5 * (P0[i * n + j] + P0[j * n + i]);
    for (long k = N - 1; k >= 0; --k) {
        for (long a = 0; a < n * n; ++a) At[a] = A[k * n * n + a] / r;
        matmul(nxt, At, T, n, n, n); /* nxt = At^T (nxt At) + Q */
        for (long i = 0; i < n; ++i)
            for (long j = 0; j < n; ++j) {
                double acc = 0.0;
                for (long l = 0; l < n; ++l) acc += At[l * n + i] * T[l * n + j];
                nxt[i * n + j] = acc + Q[i * n + j];
            }
        double *Pk = P + k * n * n;
        for (long i = 0; i < n; ++i)
            for (long j = 0; j < n; ++j) Pk[i * n + j] = 0.5 * (nxt[i * n + j] + nxt[j * n + i]);
    }
}
