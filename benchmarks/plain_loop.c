/* plain_loop.c - the damaged-GTM loop with the optimal control modification, written by
 * hand: the reference the compiled CasADi simulation is timed against.
 *
 * The same arithmetic as oc_mod's loop (eqs. 82-84, 91-93, basis 74-77, RK4), with the
 * model and gains from plain_params.h, which benchmarks/bench_codegen.py writes. It runs
 * the 40 s simulation REPEAT times and prints the best wall time per run (s), then the
 * final p, q, r (rad/s) for a consistency check. Built with -DEXACT, the weights are
 * stepped in closed form around RK4 on the rest (Strang), as oc_mod's default exact
 * weight step does; without, RK4 steps them with the rest (the coupled weight step).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include "plain_params.h"

#define NY 127
#define M 35

static double clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

static double command(double t) { /* pitch stick: piecewise linear in NB breakpoints */
  int i;
  if (t <= TB[0]) return VB[0];
  for (i = 1; i < NB; ++i)
    if (t <= TB[i]) return VB[i - 1] + (VB[i] - VB[i - 1]) * (t - TB[i - 1]) / (TB[i] - TB[i - 1]);
  return VB[NB - 1];
}

static void rhs(const double* y, double t, double* dy) {
  const double *x = y, *z = y + 3, *u = y + 9, *xm = y + 12, *ixm = y + 15, *ix = y + 18;
  const double* Th = y + 21;
  double r[3] = {0.0, command(t), 0.0}, phi[M], e[6], uad[3], v[3], uc[3], ucs[3], c[3], d[3];
  double alpha = TRIM[1] + z[1], beta = TRIM[2] + z[2], V = TRIM[4] * (1 + z[3]);
  double h = TRIM[5] * (1 + z[4]), rho = 1.225 * pow((288.15 - 0.0065 * h) / 288.15, 4.255876);
  double s = 0.5 * rho * V * V / TRIM[6];
  int i, j, k;
  for (i = 0; i < 3; ++i) {
    phi[i] = x[i]; phi[3 + i] = alpha * x[i]; phi[6 + i] = beta * x[i];
    phi[17 + i] = u[i]; phi[20 + i] = alpha * u[i]; phi[23 + i] = beta * u[i];
    for (j = 0; j < 3; ++j) phi[26 + 3 * i + j] = x[i] * x[j];
  }
  phi[9] = 1; phi[10] = TRIM[0] + z[0]; phi[11] = TRIM[3] + z[5]; phi[12] = alpha;
  phi[13] = beta; phi[14] = alpha * alpha; phi[15] = beta * beta; phi[16] = alpha * beta;
  for (i = 0; i < M; ++i) phi[i] *= s;
  for (j = 0; j < 3; ++j) { uad[j] = 0; for (i = 0; i < M; ++i) uad[j] += Th[i + M * j] * phi[i]; }
  for (i = 0; i < 3; ++i) {
    v[i] = -KP[i] * x[i] - KI[i] * ix[i] + KI[i] * r[i] - uad[i];
    for (j = 0; j < 3; ++j) v[i] -= A11D[i][j] * x[j];
    for (j = 0; j < 6; ++j) v[i] -= A12D[i][j] * z[j];
  }
  for (i = 0; i < 3; ++i) {
    uc[i] = 0; for (j = 0; j < 3; ++j) uc[i] += B1DINV[i][j] * v[j];
    ucs[i] = clip(uc[i], LO[i], HI[i]);
    dy[9 + i] = RATE[i] * (ucs[i] - u[i]);
  }
  for (i = 0; i < 3; ++i) {
    dy[i] = 0; for (j = 0; j < 3; ++j) dy[i] += A11[i][j] * x[j] + B1[i][j] * u[j];
    for (j = 0; j < 6; ++j) dy[i] += A12[i][j] * z[j];
  }
  for (i = 0; i < 6; ++i) {
    dy[3 + i] = 0; for (j = 0; j < 3; ++j) dy[3 + i] += A21[i][j] * x[j] + B2[i][j] * u[j];
    for (j = 0; j < 6; ++j) dy[3 + i] += A22[i][j] * z[j];
  }
  for (i = 0; i < 3; ++i) {
    dy[12 + i] = -KP[i] * xm[i] - KI[i] * ixm[i] + KI[i] * r[i];
    dy[15 + i] = xm[i]; dy[18 + i] = x[i];
    e[i] = ixm[i] - ix[i]; e[3 + i] = xm[i] - x[i];
  }
  for (k = 0; k < 3; ++k) { /* eq. (91): Theta_dot = -Gamma Phi (e'PB + nu Phi'Theta BtPAinvB) */
    c[k] = 0; for (i = 0; i < 6; ++i) c[k] += e[i] * PB[i][k];
    d[k] = 0; for (j = 0; j < 3; ++j) d[k] += uad[j] * BPAB[j][k];
    c[k] -= NU * d[k];
  }
#ifndef EXACT
  for (k = 0; k < 3; ++k) for (i = 0; i < M; ++i) dy[21 + i + M * k] = -GAMMA * phi[i] * c[k];
#endif
  dy[126] = 0; for (i = 0; i < 3; ++i) dy[126] += (xm[i] - x[i]) * (xm[i] - x[i]);
}

#ifdef EXACT
/* the basis (74-77) scaled by the dynamic pressure, the adaptive signal Theta' Phi and the
   error e = [ixm - ix; xm - x] at y */
static void pieces(const double* y, double* phi, double* uad, double* e) {
  const double *x = y, *z = y + 3, *u = y + 9, *xm = y + 12, *ixm = y + 15, *ix = y + 18;
  const double* Th = y + 21;
  double alpha = TRIM[1] + z[1], beta = TRIM[2] + z[2], V = TRIM[4] * (1 + z[3]);
  double h = TRIM[5] * (1 + z[4]), rho = 1.225 * pow((288.15 - 0.0065 * h) / 288.15, 4.255876);
  double s = 0.5 * rho * V * V / TRIM[6];
  int i, j;
  for (i = 0; i < 3; ++i) {
    phi[i] = x[i]; phi[3 + i] = alpha * x[i]; phi[6 + i] = beta * x[i];
    phi[17 + i] = u[i]; phi[20 + i] = alpha * u[i]; phi[23 + i] = beta * u[i];
    for (j = 0; j < 3; ++j) phi[26 + 3 * i + j] = x[i] * x[j];
  }
  phi[9] = 1; phi[10] = TRIM[0] + z[0]; phi[11] = TRIM[3] + z[5]; phi[12] = alpha;
  phi[13] = beta; phi[14] = alpha * alpha; phi[15] = beta * beta; phi[16] = alpha * beta;
  for (i = 0; i < M; ++i) phi[i] *= s;
  for (j = 0; j < 3; ++j) { uad[j] = 0; for (i = 0; i < M; ++i) uad[j] += Th[i + M * j] * phi[i]; }
  for (i = 0; i < 3; ++i) { e[i] = ixm[i] - ix[i]; e[3 + i] = xm[i] - x[i]; }
}

static double phi1(double x) { return fabs(x) < 1e-6 ? 1 + x / 2 + x * x / 6 : expm1(x) / x; }

/* the weights over h with e and Phi held, in closed form: with sigma = Gamma Phi'Phi the
   signal c = e'PB - nu Phi'Theta BtPAinvB decays as exp(-sigma h L), L = -nu BtPAinvB', so
   Theta += -Gamma h Phi (phi1(-sigma h L) c)'; phi1 of the matrix on L's eigenvalues LAM
   and spectral projectors RS (the OCM's, real on the GTM) */
static void weights(double* y, double h) {
  double phi[M], uad[3], e[6], c[3], w[3], F[3][3] = {{0}}, sig = 0;
  double* Th = y + 21;
  int i, j, k, l;
  pieces(y, phi, uad, e);
  for (k = 0; k < 3; ++k) {
    c[k] = 0; for (i = 0; i < 6; ++i) c[k] += e[i] * PB[i][k];
    for (j = 0; j < 3; ++j) c[k] -= NU * uad[j] * BPAB[j][k];
  }
  for (i = 0; i < M; ++i) sig += phi[i] * phi[i];
  sig *= GAMMA * h;
  for (l = 0; l < 3; ++l) {
    double f = phi1(-sig * NU * LAM[l]);
    for (i = 0; i < 3; ++i) for (j = 0; j < 3; ++j) F[i][j] += f * RS[l][i][j];
  }
  for (i = 0; i < 3; ++i) { w[i] = 0; for (j = 0; j < 3; ++j) w[i] += F[i][j] * c[j]; }
  for (k = 0; k < 3; ++k) for (i = 0; i < M; ++i) Th[i + M * k] -= GAMMA * h * phi[i] * w[k];
}
#endif

static void simulate(double* y) {
  static double k1[NY], k2[NY], k3[NY], k4[NY], tmp[NY];
  long n, i;
  memset(y, 0, NY * sizeof(double));
#ifndef EXACT
  for (n = 0; n < NSTEPS; ++n) {
    double t = n * DT;
    rhs(y, t, k1);
    for (i = 0; i < NY; ++i) tmp[i] = y[i] + 0.5 * DT * k1[i];
    rhs(tmp, t + 0.5 * DT, k2);
    for (i = 0; i < NY; ++i) tmp[i] = y[i] + 0.5 * DT * k2[i];
    rhs(tmp, t + 0.5 * DT, k3);
    for (i = 0; i < NY; ++i) tmp[i] = y[i] + DT * k3[i];
    rhs(tmp, t + DT, k4);
    for (i = 0; i < NY; ++i) y[i] += DT / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  }
#else
  /* Strang: half a weight step, RK4 with the weights held (rows 0-20 and J), half again */
  for (n = 0; n < NSTEPS; ++n) {
    double t = n * DT;
    weights(y, 0.5 * DT);
    memcpy(tmp, y, NY * sizeof(double));
    rhs(y, t, k1);
    for (i = 0; i < 21; ++i) tmp[i] = y[i] + 0.5 * DT * k1[i];
    tmp[126] = y[126] + 0.5 * DT * k1[126];
    rhs(tmp, t + 0.5 * DT, k2);
    for (i = 0; i < 21; ++i) tmp[i] = y[i] + 0.5 * DT * k2[i];
    tmp[126] = y[126] + 0.5 * DT * k2[126];
    rhs(tmp, t + 0.5 * DT, k3);
    for (i = 0; i < 21; ++i) tmp[i] = y[i] + DT * k3[i];
    tmp[126] = y[126] + DT * k3[126];
    rhs(tmp, t + DT, k4);
    for (i = 0; i < 21; ++i) y[i] += DT / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    y[126] += DT / 6.0 * (k1[126] + 2 * k2[126] + 2 * k3[126] + k4[126]);
    weights(y, 0.5 * DT);
  }
#endif
}

int main(void) {
  static double y[NY];
  double best = 1e300;
  int rep;
  for (rep = 0; rep < REPEAT; ++rep) {
    struct timespec a, b;
    double dt;
    clock_gettime(CLOCK_MONOTONIC, &a);
    simulate(y);
    clock_gettime(CLOCK_MONOTONIC, &b);
    dt = (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec);
    if (dt < best) best = dt;
  }
  printf("%.6g\n%.17g %.17g %.17g\n", best, y[0], y[1], y[2]);
  return 0;
}
