/* The native control loop of fosc_mj (see fosc_mj/sim/native.py): a MuJoCo `mjcb_control` in C.
 *
 * It does what Simulation._callback does in Python, line for line, so that both paths give the
 * same numbers: take one sample per control period, read x from qpos/qvel, evaluate the
 * controller (ARC/DRC from the sympy-generated kernel, or the PID / LQR-I baselines), advance
 * its state once, saturate, write ctrl, and fill the result buffers. The reference comes as a
 * table at the sample instants (controllers/reference.py computes it before the run).
 *
 * Compiled without fast-math and with -ffp-contract=off: every operation rounds as in Python.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include <mujoco/mujoco.h>

enum { KIND_ARC = 0, KIND_PID = 1, KIND_LQR = 2 };
enum { STOP_NONE = 0, STOP_STATE = 1, STOP_CONTROL = 2, STOP_QACC = 3 };
#define MAX_CONSTS 64

/* Mirrored field by field by fosc_mj.sim.native.Context (ctypes): keep the two in the same order. */
typedef struct {
  const void *data;       /* the mjData this run steps; any other mjData is left alone */
  int64_t rows, row;      /* samples to take, samples taken */
  int64_t qpos[2], qvel[2], motor;
  int64_t nsig, kind, adapt, full_adaptation, nconsts;
  int64_t stop;
  double timestep_s, period_s, limit_v;
  double state_limit[4];
  double last_call_s;     /* time of the previous callback: tells RK4's last stage from a new step */
  double stop_time_s, stop_x[4];
  const double *times_s;  /* (rows,) the instants MuJoCo's clock reaches at each sample */
  const double *ref;      /* (rows, 5) y_d and derivatives 1..4 at those instants */
  double *t_out, *x_out, *ucmd_out, *u_out, *sig_out;
  double consts[MAX_CONSTS];
  double theta[6], lower[6], upper[6];
  double xi, integral;
  double aw_rate_per_s, design_limit_v;
  double ff[7];           /* m1, m2, k, a1, a2, b1, b2 of the flatness feed-forward */
  double gain[5];         /* PID: kp, ki, kd; LQR: K */
} fosc_ctx;

#ifdef FOSC_ARC
/*KERNEL*/  /* fosc_mj.sim.native puts the A_ / O_ index enums and arc_kernel here */

/* ArcController.sample: the generated kernel, anti-windup, then theta_hat over one period. */
static double arc_sample(fosc_ctx *c, const double *x_in, const double *r, double *sig) {
  double a[A_COUNT], o[O_COUNT];
  double xi = c->xi;
  a[A_x1] = x_in[0]; a[A_x2] = x_in[1]; a[A_x3] = x_in[2]; a[A_x4] = x_in[3];
  if (xi != 0.0) a[A_x4] = x_in[3] - xi;
  for (int i = 0; i < 6; i++) a[A_th1 + i] = c->theta[i];
  for (int i = 0; i < 5; i++) a[A_r0 + i] = r[i];
  for (int64_t i = 0; i < c->nconsts; i++) a[A_m1 + i] = c->consts[i];
  arc_kernel(a, o);
  const double m2 = a[A_m2], a1 = a[A_a1], a2 = a[A_a2], w3 = a[A_w3], w4 = a[A_w4];
  const double z1 = o[O_z1], z2 = o[O_z2], z3 = o[O_z3], z4 = o[O_z4];
  double u = o[O_u];
  if (c->aw_rate_per_s > 0) {
    const double limit = c->design_limit_v;
    u += a2 * xi / a1;
    const double excess = (u > limit ? limit : u < -limit ? -limit : u) - u;
    c->xi = xi + c->period_s * (-c->aw_rate_per_s * xi + a1 / m2 * excess);
  }
  const double v4 = 0.5 * (z1 * z1 + z2 * z2 + w3 * z3 * z3 + w4 * z4 * z4);
  sig[0] = z1; sig[1] = z2; sig[2] = z3; sig[3] = z4;
  sig[4] = o[O_alpha2]; sig[5] = o[O_alpha3]; sig[6] = o[O_ua]; sig[7] = o[O_us]; sig[8] = v4;
  for (int i = 0; i < 6; i++) sig[9 + i] = c->theta[i];
  if (c->adapt) {
    double c2 = z2;
    if (c->full_adaptation) c2 -= w3 * z3 * o[O_da2_dx2] + w4 * z4 * o[O_da3_dx2];
    const double c4 = w4 * z4;
    const double *gm = a + A_g1;
    const double rate[6] = {gm[0] * c2 * o[O_phi2_1], gm[1] * c2 * o[O_phi2_2], gm[2] * c2 * o[O_phi2_3],
                            gm[3] * c4 * o[O_phi4_4], gm[4] * c4 * o[O_phi4_5], gm[5] * c4 * o[O_phi4_6]};
    for (int i = 0; i < 6; i++) { /* projection (5), sampled: controllers/projection.py */
      const double th = c->theta[i], lo = c->lower[i], hi = c->upper[i];
      const double step = ((th >= hi && rate[i] > 0) || (th <= lo && rate[i] < 0)) ? 0.0 : rate[i];
      const double next = th + c->period_s * step;
      const double above = next < lo ? lo : next;
      c->theta[i] = hi <= above ? hi : above;
    }
  }
  return u;
}

void fosc_kernel(const double *a, double *o) { arc_kernel(a, o); }
#endif

/* FlatFeedforward: desired state xd and voltage u_ff of the frictionless model. */
static double feedforward(const fosc_ctx *c, const double *r, double *xd) {
  const double m1 = c->ff[0], m2 = c->ff[1], k = c->ff[2], a1 = c->ff[3], a2 = c->ff[4];
  const double b1 = c->ff[5], b2 = c->ff[6];
  const double y = r[0], y1 = r[1], y2 = r[2], y3 = r[3], y4 = r[4];
  const double q = y + (m1 * y2 + b1 * y1) / k;
  const double q1 = y1 + (m1 * y3 + b1 * y2) / k;
  const double q2 = y2 + (m1 * y4 + b1 * y3) / k;
  xd[0] = y; xd[1] = y1; xd[2] = q; xd[3] = q1;
  return (m2 * q2 + (a2 + b2) * q1 + k * (q - y)) / a1;
}

static double linear_sample(fosc_ctx *c, const double *x, const double *r, double *sig) {
  double xd[4];
  const double u_ff = feedforward(c, r, xd);
  const double *g = c->gain;
  double u;
  if (c->kind == KIND_PID) { /* PidController.sample */
    const double e = r[0] - x[0], e_dot = r[1] - x[1];
    u = u_ff + g[0] * e + g[1] * c->integral + g[2] * e_dot;
    sig[0] = e; sig[1] = c->integral; sig[2] = u_ff;
    c->integral += c->period_s * e;
  } else { /* LqrController.sample */
    const double e0 = x[0] - xd[0], e1 = x[1] - xd[1], e2 = x[2] - xd[2], e3 = x[3] - xd[3];
    u = u_ff - (g[0] * e0 + g[1] * e1 + g[2] * e2 + g[3] * e3 + g[4] * c->integral);
    sig[0] = e0; sig[1] = c->integral; sig[2] = u_ff;
    c->integral += c->period_s * e0;
  }
  return u;
}

/* One controller sample at (x, r): what Controller.sample returns, the state advanced once. */
double fosc_sample(fosc_ctx *c, const double *x, const double *r, double *sig) {
#ifdef FOSC_ARC
  if (c->kind == KIND_ARC) return arc_sample(c, x, r, sig);
#endif
  return linear_sample(c, x, r, sig);
}

static fosc_ctx *current = NULL;

/* The context the callback serves; returns the one it replaces (so runs can nest). */
fosc_ctx *fosc_set_context(fosc_ctx *c) {
  fosc_ctx *previous = current;
  current = c;
  return previous;
}

/* Simulation._divergence, on the state a new sample starts from. */
static int64_t diverged(fosc_ctx *c, const mjData *d, const double *x) {
  for (int i = 0; i < 4; i++)
    if (!isfinite(x[i]) || fabs(x[i]) > c->state_limit[i]) return STOP_STATE;
  if (c->row > 0 && !isfinite(c->ucmd_out[c->row - 1])) return STOP_CONTROL;
  if (d->warning[mjWARN_BADQACC].number > 0) return STOP_QACC;
  return STOP_NONE;
}

void fosc_control(const mjModel *m, mjData *d) {
  (void)m;
  fosc_ctx *c = current;
  if (c == NULL || (const void *)d != c->data || c->stop) return;
  const double t = d->time, h = c->timestep_s;
  const double previous = c->last_call_s;
  c->last_call_s = t;
  if (c->row >= c->rows || t < c->times_s[c->row] - 0.25 * h) return;
  /* RK4 calls back at t, t + h/2, t + h/2, t + h: the last stage reaches the next sample instant
   * before the step is done. A new step starts where the previous call left the clock. */
  if (previous > t - 0.75 * h && previous < t - 0.25 * h) return;
  const double x[4] = {d->qpos[c->qpos[0]], d->qvel[c->qvel[0]], d->qpos[c->qpos[1]], d->qvel[c->qvel[1]]};
  const int64_t stop = diverged(c, d, x);
  if (stop != STOP_NONE) {
    c->stop = stop;
    c->stop_time_s = t;
    for (int i = 0; i < 4; i++) c->stop_x[i] = x[i];
    return;
  }
  const int64_t row = c->row;
  const double *r = c->ref + 5 * row;
  double *sig = c->sig_out + c->nsig * row;
  const double u = fosc_sample(c, x, r, sig);
  const double limit = c->limit_v;
  double applied = u > limit ? limit : u < -limit ? -limit : u;
  if (!isfinite(u)) applied = 0.0;
  d->ctrl[c->motor] = applied;
  c->t_out[row] = t;
  for (int i = 0; i < 4; i++) c->x_out[4 * row + i] = x[i];
  c->ucmd_out[row] = u;
  c->u_out[row] = applied;
  c->row = row + 1;
}
