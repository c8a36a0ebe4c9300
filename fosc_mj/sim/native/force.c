/* The plant's applied forces at every callback (Plant.apply_disturbances in Python): the constant
 * -Delta_n of each cart plus the `disturbance` effect's force on its cart,
 * disturbance_force(t, amplitude, frequency, start, begin, end) (fosc_mj/plant/effects/disturbance.py,
 * printed as C by formula_c), summed from 0.0 as LoopEffects.forces sums. */
static void plant_force(fosc_ctx *c, mjData *d) {
  const double *p = c->force_args;
  const double f = 0.0 + disturbance_force(d->time, p[0], p[1], p[2], p[3], p[4]);
  d->qfrc_applied[c->qvel[0]] = c->force_base[0] + (c->force_cart == 1 ? f : 0.0);
  d->qfrc_applied[c->qvel[1]] = c->force_base[1] + (c->force_cart == 2 ? f : 0.0);
}
