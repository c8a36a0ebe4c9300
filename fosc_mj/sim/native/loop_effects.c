/* The loop effects the compiled loop runs (fosc_mj.plant.effects.loop.LoopEffects in Python), from
 * the same formulas: loop_measure, the measurement effects in registry order before the sensors
 * (`encoder`: quantise(y, resolution) and backward_difference(q, last, period, first);
 * `sensor_noise`: noisy(value, std, draw) with the draws taken ahead by the effect's own
 * generator); loop_actuate, the `delay` effect's FIFO of whole periods.
 * fosc_mj.sim.native.bind.configure_loop fills the stages' kinds and parameters.
 */

static void loop_measure(fosc_ctx *c, int64_t row, const double *x, double *s) {
  for (int i = 0; i < 4; i++) s[i] = x[i];
  const int64_t first = c->loop_first;
  c->loop_first = 0;
  for (int64_t k = 0; k < c->loop_stages; k++) {
    const double *p = c->loop_param + 2 * k;
    if (c->loop_kind[k] == LOOPSTAGE_ENCODER) {
      double *last = c->loop_last + 2 * k;
      const double q1 = quantise(s[0], p[0]);
      const double q2 = quantise(s[2], p[0]);
      if (first) last[0] = q1, last[1] = q2;
      s[1] = backward_difference(q1, last[0], p[1], first);
      s[3] = backward_difference(q2, last[1], p[1], first);
      s[0] = q1, s[2] = q2;
      last[0] = q1, last[1] = q2;
    } else if (c->loop_kind[k] == LOOPSTAGE_NOISE) {
      const double *e = c->loop_draws + 4 * row;
      s[0] = noisy(s[0], p[0], e[0]);
      s[2] = noisy(s[2], p[0], e[1]);
      s[1] = noisy(s[1], p[1], e[2]);
      s[3] = noisy(s[3], p[1], e[3]);
    }
  }
}

static double loop_actuate(fosc_ctx *c, double u) {
  const int64_t h = c->act_head;
  const double out = c->act_buffer[h];
  c->act_buffer[h] = u;
  c->act_head = (h + 1) % c->act_delay;
  return out;
}
