// HalfCheetah (Gymnasium half_cheetah.xml) MuJoCo speed benchmark.
// One env step = set 6 ctrl values ~ U[-1,1], then mj_step x FRAME_SKIP (5).
// mj_resetData every RESET_EVERY env steps. Single thread.
//
// usage: cheetah_bench model.xml [n_env_steps=200000] [warmup_env_steps=20000]
//                                 [rne_post=0] [seed=1]
//   rne_post=1 additionally calls mj_rnePostConstraint after the 5 mj_steps,
//   as Gymnasium's MujocoEnv._step_mujoco_simulation does.
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include <mujoco/mujoco.h>

#define FRAME_SKIP 5
#define RESET_EVERY 1000

static uint64_t rng_state;
static inline uint64_t splitmix64(void) {
  uint64_t z = (rng_state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
static inline double uniform_pm1(void) {  // U[-1,1)
  return (double)(splitmix64() >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

static double now_sec(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static long nwarn_total(const mjData* d) {
  long s = 0;
  for (int i = 0; i < mjNWARNING; i++) s += d->warning[i].number;
  return s;
}

static double last_rootx;  // rootx just before the last reset (sanity)
static void run(const mjModel* m, mjData* d, long n, int rne_post,
                long* nwarn) {
  long since_reset = 0;
  for (long i = 0; i < n; i++) {
    for (int a = 0; a < m->nu; a++) d->ctrl[a] = uniform_pm1();
    for (int k = 0; k < FRAME_SKIP; k++) mj_step(m, d);
    if (rne_post) mj_rnePostConstraint(m, d);
    if (++since_reset == RESET_EVERY) {
      *nwarn += nwarn_total(d);
      last_rootx = d->qpos[0];
      mj_resetData(m, d);
      since_reset = 0;
    }
  }
  *nwarn += nwarn_total(d);
}

int main(int argc, char** argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s model.xml [n] [warmup] [rne_post] [seed]\n",
            argv[0]);
    return 1;
  }
  long n = argc > 2 ? atol(argv[2]) : 200000;
  long warm = argc > 3 ? atol(argv[3]) : 20000;
  int rne_post = argc > 4 ? atoi(argv[4]) : 0;
  rng_state = argc > 5 ? strtoull(argv[5], NULL, 10) : 1;

  char err[1000] = "";
  mjModel* m = mj_loadXML(argv[1], NULL, err, sizeof(err));
  if (!m) {
    fprintf(stderr, "load error: %s\n", err);
    return 1;
  }
  mjData* d = mj_makeData(m);
  printf("MuJoCo %s (mj_version %d); nq=%d nv=%d nu=%d timestep=%g "
         "frame_skip=%d env_dt=%g\n",
         mj_versionString(), mj_version(), (int)m->nq, (int)m->nv, (int)m->nu,
         m->opt.timestep, FRAME_SKIP, m->opt.timestep * FRAME_SKIP);

  long nwarn = 0;
  run(m, d, warm, rne_post, &nwarn);  // warm-up
  mj_resetData(m, d);
  nwarn = 0;

  double t0 = now_sec();
  run(m, d, n, rne_post, &nwarn);
  double t1 = now_sec();
  double dt = t1 - t0;

  double sps = n / dt;
  printf("env_steps=%ld time=%.4f s  env_steps/s=%.0f  mj_step/s=%.0f  "
         "us/env_step=%.3f  rne_post=%d  warnings=%ld  rootx_before_last_reset=%.4f time_sim=%.2f\n",
         n, dt, sps, sps * FRAME_SKIP, 1e6 * dt / n, rne_post, nwarn,
         last_rootx, d->time);

  mj_deleteData(d);
  mj_deleteModel(m);
  return 0;
}
